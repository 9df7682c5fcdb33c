// The settings of the autoencoder's loss L1 + lambda L2 (docs/design.md section 7), torch-free so that training
// options, requests and manifests can carry them.
//
// The paper (section 4.4) writes L1 = ||Pi S - X||_F^2 and L2 = ||D^S - D^X||_F^2 with D^X_ij = ||X_i - X_j||^2:
// squared distances, and Frobenius norms, i.e. sums. Both are options here, measured in docs/results.md
// ("The distance loss as the paper states it"):
//   form       kSquared   D_ij = ||x_i - x_j||^2, the paper's; exact over all pairs at O(#V) cost (the moments
//                         of the centred coordinates give the whole sum), so no resampling is needed for any size.
//              kEuclidean D_ij = ||x_i - x_j||, evaluated a block of rows at a time (O(#V^2) work, little memory).
//   reduction  kMean      L1 averaged over vertices, L2 over the #V^2 pairs: lambda weighs a per-vertex error
//                         against a per-pair one whatever the template's size.
//              kSum       the paper's Frobenius norms: L1 summed over vertices, L2 over pairs; relative to kMean,
//                         lambda is worth #V times more (5,000 on FAUST_r, ~15,000 on GALLOP).
#pragma once

#include <string_view>

#include "absl/status/statusor.h"

namespace meshae::nn {

enum class DistanceLossForm { kSquared, kEuclidean };
enum class LossReduction { kMean, kSum };

const char* DistanceLossFormName(DistanceLossForm form);  // "squared", "euclidean"
const char* LossReductionName(LossReduction reduction);   // "mean", "sum"
// InvalidArgument naming the accepted values (quoting at most 32 characters of the input).
absl::StatusOr<DistanceLossForm> ParseDistanceLossForm(std::string_view name);
absl::StatusOr<LossReduction> ParseLossReduction(std::string_view name);

struct ReconstructionLossOptions {
  double distance_weight = 0;  // lambda; 0: L1 alone
  DistanceLossForm form = DistanceLossForm::kSquared;
  LossReduction reduction = LossReduction::kMean;
  // Euclidean form: L2 over a random subset of this many template vertices when the template has more (the paper
  // resamples to 20,000 "only during the loss computation", for the matrices' memory), the same subset for both
  // distance matrices; with the sum reduction the subset's mean is scaled to all #V^2 pairs. The squared form needs
  // no subset and ignores this.
  int max_vertices = 20000;
};

}  // namespace meshae::nn
