#include "core/nn/reconstruction_loss.h"

#include <algorithm>
#include <numeric>
#include <vector>

namespace meshae::nn {
namespace {

constexpr int64_t kBlockElements = int64_t{1} << 20;  // rows per block: about a million pairs (4 MB a matrix)
constexpr double kCoincident = 1e-9;                   // predicted distances below this carry no gradient

// Distances from one block of centred rows to all of them (rows by m): sqrt(|a|^2 + |b|^2 - 2 a.b), clamped at 0.
torch::Tensor BlockDistances(const torch::Tensor& block, const torch::Tensor& block_norms, const torch::Tensor& all,
                             const torch::Tensor& all_norms) {
  torch::Tensor squared = torch::addmm(block_norms.unsqueeze(1) + all_norms.unsqueeze(0), block, all.t(), 1.0, -2.0);
  return squared.clamp_min_(0.0).sqrt_();
}

class DistanceLossFunction : public torch::autograd::Function<DistanceLossFunction> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* context, const torch::Tensor& predicted,
                               const torch::Tensor& target) {
    const int64_t m = predicted.size(0);
    if (m == 0) return torch::zeros({}, predicted.options().requires_grad(false));
    const torch::Tensor p = predicted - predicted.mean(0, /*keepdim=*/true);
    const torch::Tensor t = target.to(predicted.scalar_type()) - target.mean(0, /*keepdim=*/true);
    const torch::Tensor p_norms = p.pow(2).sum(1), t_norms = t.pow(2).sum(1);
    const bool want_gradient = predicted.requires_grad();
    torch::Tensor gradient = want_gradient ? torch::empty_like(p) : torch::Tensor();
    const int64_t rows = std::max<int64_t>(1, kBlockElements / std::max<int64_t>(m, 1));
    double sum = 0;
    for (int64_t r0 = 0; r0 < m; r0 += rows) {
      const int64_t r1 = std::min(m, r0 + rows);
      const torch::Tensor pb = p.slice(0, r0, r1);
      const torch::Tensor pd = BlockDistances(pb, p_norms.slice(0, r0, r1), p, p_norms);
      const torch::Tensor td = BlockDistances(t.slice(0, r0, r1), t_norms.slice(0, r0, r1), t, t_norms);
      torch::Tensor difference = pd - td;
      sum += difference.pow(2).sum().item<double>();
      if (!want_gradient) continue;
      // w = (P - D) / P where P is not ~0; the diagonal's w multiplies Xhat_a - Xhat_a and drops out.
      torch::Tensor w = torch::where(pd > kCoincident, difference.div_(pd.clamp_min(kCoincident)),
                                     torch::zeros({}, pd.options()));
      gradient.slice(0, r0, r1).copy_(pb * w.sum(1, /*keepdim=*/true) - torch::mm(w, p));
    }
    const double pairs = static_cast<double>(m) * static_cast<double>(m);
    if (want_gradient) {
      gradient.mul_(4.0 / pairs);
      context->save_for_backward({gradient});
    }
    return torch::full({}, sum / pairs, predicted.options().requires_grad(false));
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* context,
                                                 torch::autograd::variable_list grad_outputs) {
    const torch::Tensor gradient = context->get_saved_variables()[0];
    return {gradient * grad_outputs[0], torch::Tensor()};
  }
};

}  // namespace

torch::Tensor DistanceLoss(const torch::Tensor& predicted, const torch::Tensor& target) {
  return DistanceLossFunction::apply(predicted, target.detach());
}

torch::Tensor ReconstructionLoss(const torch::Tensor& predicted, const torch::Tensor& target, double distance_weight,
                                 int max_vertices, std::mt19937_64* generator) {
  torch::Tensor loss = (predicted - target).pow(2).sum(1).mean();
  if (distance_weight <= 0) return loss;
  const int64_t n = target.size(0);
  torch::Tensor p = predicted, t = target;
  if (n > max_vertices) {
    std::vector<int64_t> all(n);
    std::iota(all.begin(), all.end(), 0);
    if (generator != nullptr) std::shuffle(all.begin(), all.end(), *generator);
    all.resize(max_vertices);
    const torch::Tensor subset = torch::tensor(all, torch::kInt64);
    p = predicted.index_select(0, subset);  // the SAME subset for both distance matrices
    t = target.index_select(0, subset);
  }
  return loss + distance_weight * DistanceLoss(p, t);
}

}  // namespace meshae::nn
