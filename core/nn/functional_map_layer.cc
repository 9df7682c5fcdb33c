#include "core/nn/functional_map_layer.h"

namespace meshae::nn {
namespace {

// re and im of the resolvent of a spectrum already divided by the joint maximum (gamma 0.5).
std::pair<torch::Tensor, torch::Tensor> Resolvent(const torch::Tensor& scaled) {
  const torch::Tensor g = scaled.clamp_min(0).sqrt();
  const torch::Tensor denominator = g * g + 1;
  return {g / denominator, 1.0 / denominator};
}

torch::Tensor Identity(const torch::Tensor& like) {
  const int64_t k = like.size(-1);
  return torch::eye(k, like.options()).expand_as(like);
}

}  // namespace

torch::Tensor ResolventMask(const torch::Tensor& source_eigenvalues, const torch::Tensor& target_eigenvalues) {
  torch::NoGradGuard no_grad;
  // Joint scaling per pair (over the last dimension of both), so the two spectra stay comparable; a spectrum of
  // zeros (a single constant function) stays zero.
  const torch::Tensor scale = torch::maximum(std::get<0>(source_eigenvalues.max(-1, /*keepdim=*/true)),
                                             std::get<0>(target_eigenvalues.max(-1, /*keepdim=*/true)));
  const torch::Tensor safe = torch::where(scale > 0, scale, torch::ones_like(scale));
  const auto [re_s, im_s] = Resolvent(source_eigenvalues / safe);
  const auto [re_t, im_t] = Resolvent(target_eigenvalues / safe);
  // (..., k_t, 1) against (..., 1, k_s).
  return (re_t.unsqueeze(-1) - re_s.unsqueeze(-2)).square() + (im_t.unsqueeze(-1) - im_s.unsqueeze(-2)).square();
}

torch::Tensor SolveFunctionalMapLayer(const torch::Tensor& source_coefficients,
                                      const torch::Tensor& target_coefficients, const torch::Tensor& mask,
                                      const FunctionalMapLayerOptions& options) {
  TORCH_CHECK(source_coefficients.dim() >= 2 && target_coefficients.dim() == source_coefficients.dim(),
              "functional map layer: coefficients must be (..., k, d) alike");
  TORCH_CHECK(source_coefficients.size(-1) == target_coefficients.size(-1),
              "functional map layer: source and target have different descriptor counts");
  const int64_t ks = source_coefficients.size(-2), kt = target_coefficients.size(-2);
  TORCH_CHECK(mask.size(-2) == kt && mask.size(-1) == ks, "functional map layer: the mask must be k_t by k_s");
  const torch::Tensor& a = source_coefficients;
  const torch::Tensor aat = torch::matmul(a, a.transpose(-1, -2));                      // (..., k_s, k_s)
  // One system per row r of C: A A^T + mu diag(mask_r), stacked along a new dimension before the last two.
  const torch::Tensor systems = aat.unsqueeze(-3) + torch::diag_embed(options.mu * mask);  // (..., k_t, k_s, k_s)
  const torch::Tensor rhs = torch::matmul(target_coefficients, a.transpose(-1, -2));     // (..., k_t, k_s): A B_r^T
  const torch::Tensor factor = torch::linalg_cholesky(systems);
  return torch::cholesky_solve(rhs.unsqueeze(-1), factor).squeeze(-1);                   // (..., k_t, k_s)
}

torch::Tensor FunctionalMapPairLoss(const torch::Tensor& c12, const torch::Tensor& c21, double bijectivity_weight,
                                    double orthogonality_weight) {
  const torch::Tensor eye = Identity(c12);
  const torch::Tensor bijectivity =
      (torch::matmul(c12, c21) - eye).square().sum() + (torch::matmul(c21, c12) - eye).square().sum();
  const torch::Tensor orthogonality = (torch::matmul(c12.transpose(-1, -2), c12) - eye).square().sum() +
                                      (torch::matmul(c21.transpose(-1, -2), c21) - eye).square().sum();
  return bijectivity_weight * bijectivity + orthogonality_weight * orthogonality;
}

}  // namespace meshae::nn
