// The differentiable functional-map layer of stage 1 (docs/design.md section 8), in LibTorch: from learned features
// projected onto each shape's first k eigenfunctions, A_i = Phi_i^T M_i F_i (k by d), the map C_12 (k by k, a_2 =
// C_12 a_1) minimising
//   ||C A_1 - A_2||^2 + mu sum_rc mask_rc C_rc^2,   mask: the resolvent mask of the two spectra (gamma 0.5),
// the same problem as core/fmap/functional_map.h solves in double for axiomatic matching. The penalty is diagonal
// per row of C, so row r solves the k by k SPD system (A_1 A_1^T + mu diag(mask_r)) c_r^T = A_1 A_2,r^T; all k rows
// (and any leading batch of pairs) go to one batched Cholesky solve, and gradients flow through it to the features.
// And the unsupervised losses on a pair of maps: bijectivity in both orders and orthogonality of both.
#pragma once

#include <torch/torch.h>

namespace meshae::nn {

struct FunctionalMapLayerOptions {
  double mu = 100;  // weight of the resolvent commutativity term (docs/design.md section 8)
};

// The resolvent mask (Ren et al. 2019) for C_source_to_target: k_t by k_s (with leading batch dimensions when the
// spectra have them), from the two spectra scaled by their joint maximum, g = lambda^0.5, re = g / (g^2 + 1),
// im = 1 / (g^2 + 1), mask_rc = (re_t,r - re_s,c)^2 + (im_t,r - im_s,c)^2. Equals core/fmap's
// LaplacianCommutativityMask(kResolvent). Not differentiated (the spectra are inputs, not learned).
torch::Tensor ResolventMask(const torch::Tensor& source_eigenvalues, const torch::Tensor& target_eigenvalues);

// C_source_to_target (..., k_t, k_s) from source coefficients (..., k_s, d), target coefficients (..., k_t, d) and
// the mask (..., k_t, k_s). Differentiable in both coefficient tensors. Every row system is SPD when mu > 0 and
// the mask is positive, or when A_s has full row rank; a singular one makes the Cholesky throw (c10::Error), which
// the caller turns into its status.
torch::Tensor SolveFunctionalMapLayer(const torch::Tensor& source_coefficients,
                                      const torch::Tensor& target_coefficients, const torch::Tensor& mask,
                                      const FunctionalMapLayerOptions& options = {});

// The stage-1 loss of a pair of maps (k by k each, or batched (..., k, k)), summed over the batch:
//   ||C12 C21 - I||^2 + ||C21 C12 - I||^2 + ||C12^T C12 - I||^2 + ||C21^T C21 - I||^2   (squared Frobenius norms)
// weights bijectivity / orthogonality (docs/design.md section 8: 1 and 1).
torch::Tensor FunctionalMapPairLoss(const torch::Tensor& c12, const torch::Tensor& c21,
                                    double bijectivity_weight = 1, double orthogonality_weight = 1);

}  // namespace meshae::nn
