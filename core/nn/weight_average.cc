#include "core/nn/weight_average.h"

#include <utility>

namespace meshae::nn {

WeightAverage::WeightAverage(std::vector<torch::Tensor> parameters, double decay)
    : parameters_(std::move(parameters)), decay_(decay) {
  torch::NoGradGuard no_grad;
  average_.reserve(parameters_.size());
  for (const torch::Tensor& p : parameters_) average_.push_back(p.detach().clone());
}

void WeightAverage::Update() {
  torch::NoGradGuard no_grad;
  // avg + (1 - d) (w - avg) = d avg + (1 - d) w
  for (size_t i = 0; i < parameters_.size(); ++i) average_[i].lerp_(parameters_[i].detach(), 1.0 - decay_);
}

void WeightAverage::CopyInto() {
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < parameters_.size(); ++i) parameters_[i].copy_(average_[i]);
}

void WeightAverage::Reset() {
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < parameters_.size(); ++i) average_[i].copy_(parameters_[i].detach());
}

void WeightAverage::Save(torch::serialize::OutputArchive& archive) const {
  for (size_t i = 0; i < average_.size(); ++i) archive.write(std::to_string(i), average_[i]);
}

bool WeightAverage::Load(torch::serialize::InputArchive& archive) {
  std::vector<torch::Tensor> loaded(average_.size());
  for (size_t i = 0; i < average_.size(); ++i) {
    if (!archive.try_read(std::to_string(i), loaded[i]) || !loaded[i].sizes().equals(average_[i].sizes())) {
      return false;
    }
  }
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < average_.size(); ++i) average_[i].copy_(loaded[i]);
  return true;
}

}  // namespace meshae::nn
