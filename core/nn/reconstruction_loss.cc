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

torch::Tensor SquaredDistanceLoss(const torch::Tensor& predicted, const torch::Tensor& target) {
  const int64_t m = predicted.size(0);
  if (m == 0) return torch::zeros({}, predicted.options());
  // Double: the moments are sums over every vertex, and the loss of a good fit is tiny beside each of them.
  const torch::Tensor p0 = predicted.to(torch::kFloat64), t0 = target.detach().to(torch::kFloat64);
  const torch::Tensor p = p0 - p0.mean(0, /*keepdim=*/true);
  const torch::Tensor t = t0 - t0.mean(0, /*keepdim=*/true);
  const torch::Tensor e = p - t;
  const torch::Tensor u = (e * (p + t)).sum(1);  // |p|^2 - |t|^2, without the cancellation of the difference
  // 3 x 3 moments as elementwise products summed over the vertices: exact float64, whatever the matmul precision.
  auto moment = [](const torch::Tensor& a, const torch::Tensor& b) {
    return (a.unsqueeze(2) * b.unsqueeze(1)).sum(0);  // a^T b
  };
  auto trace_of_product = [](const torch::Tensor& a, const torch::Tensor& b) { return (a * b.t()).sum(); };
  const torch::Tensor ee = moment(e, e), pp = moment(p, p), tt = moment(t, t);
  const torch::Tensor et = moment(e, t), ep = moment(e, p);
  const torch::Tensor g_norm = trace_of_product(ee, pp) + 2.0 * trace_of_product(et, ep) + trace_of_product(tt, ee);
  const double md = static_cast<double>(m);
  const torch::Tensor sum = 2.0 * md * u.pow(2).sum() + 2.0 * u.sum().pow(2) + 4.0 * g_norm;
  return (sum / (md * md)).to(predicted.scalar_type());
}

torch::Tensor ReconstructionLoss(const torch::Tensor& predicted, const torch::Tensor& target,
                                 const ReconstructionLossOptions& options, std::mt19937_64* generator) {
  const bool sum = options.reduction == LossReduction::kSum;
  const torch::Tensor squared_errors = (predicted - target).pow(2).sum(1);
  torch::Tensor loss = sum ? squared_errors.sum() : squared_errors.mean();
  if (options.distance_weight <= 0) return loss;
  const int64_t n = target.size(0);
  const int max_vertices = std::max(2, options.max_vertices);
  torch::Tensor p = predicted, t = target;
  // The squared form is exact over every pair at any size; only the Euclidean one needs a subset.
  if (options.form == DistanceLossForm::kEuclidean && n > max_vertices) {
    std::vector<int64_t> all(n);
    std::iota(all.begin(), all.end(), 0);
    if (generator != nullptr) std::shuffle(all.begin(), all.end(), *generator);
    all.resize(max_vertices);
    const torch::Tensor subset = torch::tensor(all, torch::kInt64);
    p = predicted.index_select(0, subset);  // the SAME subset for both distance matrices
    t = target.index_select(0, subset);
  }
  const torch::Tensor l2 =
      options.form == DistanceLossForm::kSquared ? SquaredDistanceLoss(p, t) : DistanceLoss(p, t);
  // Sum: the mean over the (sampled) pairs times all n^2 pairs, an unbiased estimate of the full sum.
  const double pairs = static_cast<double>(n) * static_cast<double>(n);
  return loss + (sum ? options.distance_weight * pairs : options.distance_weight) * l2;
}

}  // namespace meshae::nn
