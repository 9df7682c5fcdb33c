// An exponential moving average of a module's parameters (Polyak averaging), for training with noisy steps.
//
// Why: batch-1 Adam at a constant learning rate keeps moving around a minimum by about one step; the average of
// the recent weights sits nearer its centre (how much that buys depends on the learning rate: little at FAUST_r's
// final 5e-5, more after the paper's schedule, which ends at 3.4e-4). While the weights still move fast it hurts:
// averaging weights that drift shrinks the output (GALLOP at epoch 34, lr 7e-4: every shape too small, a worse
// score than the last weights). The figures: docs/results.md, "Training options in short". After every
// optimiser step Update() sets avg = decay avg + (1 - decay) w; CopyInto() writes the average into the
// parameters (at the end of training). The average starts at the parameters it was built from.
#pragma once

#include <string>
#include <vector>

#include <torch/torch.h>

namespace meshae::nn {

class WeightAverage {
 public:
  // `decay` in [0, 1); the average covers about 1 / (1 - decay) steps.
  WeightAverage(std::vector<torch::Tensor> parameters, double decay);

  void Update();
  void CopyInto();  // parameters <- average
  void Reset();     // average <- parameters

  // Tensors "0", "1", ... in parameter order. Load returns false (and changes nothing) when the archive holds no
  // average of this shape, e.g. a checkpoint written without averaging: the caller then starts afresh.
  void Save(torch::serialize::OutputArchive& archive) const;
  bool Load(torch::serialize::InputArchive& archive);

  const std::vector<torch::Tensor>& average() const { return average_; }

 private:
  std::vector<torch::Tensor> parameters_, average_;
  double decay_;
};

}  // namespace meshae::nn
