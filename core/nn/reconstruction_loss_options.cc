#include "core/nn/reconstruction_loss_options.h"

#include <string>

#include "absl/strings/str_cat.h"

namespace meshae::nn {
namespace {

std::string Shown(std::string_view name) {
  return absl::StrCat("'", std::string(name.substr(0, 32)), name.size() > 32 ? "...'" : "'");
}

}  // namespace

const char* DistanceLossFormName(DistanceLossForm form) {
  return form == DistanceLossForm::kSquared ? "squared" : "euclidean";
}

const char* LossReductionName(LossReduction reduction) { return reduction == LossReduction::kMean ? "mean" : "sum"; }

absl::StatusOr<DistanceLossForm> ParseDistanceLossForm(std::string_view name) {
  if (name == "squared") return DistanceLossForm::kSquared;
  if (name == "euclidean") return DistanceLossForm::kEuclidean;
  return absl::InvalidArgumentError(
      absl::StrCat("distance loss form ", Shown(name), ": expected squared (the paper's) or euclidean"));
}

absl::StatusOr<LossReduction> ParseLossReduction(std::string_view name) {
  if (name == "mean") return LossReduction::kMean;
  if (name == "sum") return LossReduction::kSum;
  return absl::InvalidArgumentError(
      absl::StrCat("loss reduction ", Shown(name), ": expected mean or sum (the paper's Frobenius norms)"));
}

}  // namespace meshae::nn
