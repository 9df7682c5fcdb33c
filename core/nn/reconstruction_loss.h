// The autoencoder's training loss (docs/design.md section 7): L1 + lambda L2, where
//   L1 = sum (or mean) over template vertices v of ||Xhat_v - X_v||^2                         (point-to-point)
//   L2 = sum (or mean) over pairs (a, b) of a vertex subset S of (D(X_a, X_b) - D(Xhat_a, Xhat_b))^2 (distances)
// X the target on the template's ordering, Xhat the reconstruction, D the squared (the paper's) or plain
// Euclidean distance, S every vertex (the squared form, at any size) or, for the Euclidean form above
// `max_vertices`, a random subset of that many, the SAME S for both distance matrices. The options:
// core/nn/reconstruction_loss_options.h.
#pragma once

#include <random>

#include <torch/torch.h>

#include "core/nn/reconstruction_loss_options.h"

namespace meshae::nn {

// L2 with squared distances, mean over every pair of rows of `predicted` and `target` (both m by 3), exact and in
// O(m): with both sets centred (distances do not see translations), p_a the predicted and t_a the target rows,
//   u_a = |p_a|^2 - |t_a|^2,  G = P P^T - T T^T = E P^T + T E^T  (E = P - T),
//   D^P_ab - D^T_ab = u_a + u_b - 2 G_ab, and G 1 = 0 (centred), so
//   sum_ab (D^P_ab - D^T_ab)^2 = 2 m sum_a u_a^2 + 2 (sum_a u_a)^2 + 4 ||G||_F^2,
//   ||G||_F^2 = tr(E^T E P^T P) + 2 tr(E^T T E^T P) + tr(T^T T E^T E)   (3 x 3 moments).
// Near a fit E and u are small and so is every term. A rigid motion of the target is also a zero of L2 while E is
// then as large as the shape: the traces are large and cancel to ~0 there (one of them has a sign), which is why the
// whole loss is evaluated in double (tests/core/nn/reconstruction_loss_test.cc checks both cases against the
// pairwise definition). Autograd differentiates it.
torch::Tensor SquaredDistanceLoss(const torch::Tensor& predicted, const torch::Tensor& target);

// L2 with Euclidean distances, mean over every pair of rows of `predicted` and `target` (both m by 3),
// differentiable in `predicted`.
// Why not torch::cdist and autograd: that builds and keeps several m by m matrices per step (5k vertices: 100 MB
// each; GALLOP's 15k: 900 MB), whose fresh pages alone cost seconds per step where page faults are slow
// (core/common/memory_reuse.h), and cdist's CPU backward is slow anyway (docs/benchmarks.md). This computes the
// loss and its gradient together, a block of rows at a time, in memory that stays small:
//   dL2/dXhat_a = 4 / m^2 * sum_b w_ab (Xhat_a - Xhat_b),  w_ab = 1 - D_ab / P_ab  (0 where P_ab ~ 0),
// with P and D the predicted and target distances, from centred coordinates (|a|^2 + |b|^2 - 2 a.b).
torch::Tensor DistanceLoss(const torch::Tensor& predicted, const torch::Tensor& target);

// `predicted` and `target` #V by 3. `generator` draws the subset when #V > options.max_vertices (null: the first
// max_vertices vertices). A float32 scalar.
torch::Tensor ReconstructionLoss(const torch::Tensor& predicted, const torch::Tensor& target,
                                 const ReconstructionLossOptions& options, std::mt19937_64* generator);

}  // namespace meshae::nn
