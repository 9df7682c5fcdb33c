// The autoencoder's training loss (docs/design.md section 7): L1 + lambda L2, where
//   L1 = mean over template vertices v of ||Xhat_v - X_v||^2                       (point-to-point)
//   L2 = mean over pairs (a, b) of a vertex subset S of (||X_a - X_b|| - ||Xhat_a - Xhat_b||)^2   (distances)
// X the target on the template's ordering, Xhat the reconstruction, S every vertex or, above `max_vertices`, a
// random subset of that many, the SAME S for both distance matrices.
#pragma once

#include <random>

#include <torch/torch.h>

namespace meshae::nn {

// L2 over every pair of rows of `predicted` and `target` (both m by 3), differentiable in `predicted`.
// Why not torch::cdist and autograd: that builds and keeps several m by m matrices per step (5k vertices: 100 MB
// each; GALLOP's 15k: 900 MB), whose fresh pages alone cost seconds per step where page faults are slow
// (core/common/memory_reuse.h), and cdist's CPU backward is slow anyway (docs/benchmarks.md). This computes the
// loss and its gradient together, a block of rows at a time, in memory that stays small:
//   dL2/dXhat_a = 4 / m^2 * sum_b w_ab (Xhat_a - Xhat_b),  w_ab = 1 - D_ab / P_ab  (0 where P_ab ~ 0),
// with P and D the predicted and target distances, from centred coordinates (|a|^2 + |b|^2 - 2 a.b).
torch::Tensor DistanceLoss(const torch::Tensor& predicted, const torch::Tensor& target);

// `predicted` and `target` #V by 3; `distance_weight` = lambda (0: L1 alone).
// `generator` draws the subset when #V > max_vertices (null: the first max_vertices vertices).
torch::Tensor ReconstructionLoss(const torch::Tensor& predicted, const torch::Tensor& target, double distance_weight,
                                 int max_vertices, std::mt19937_64* generator);

}  // namespace meshae::nn
