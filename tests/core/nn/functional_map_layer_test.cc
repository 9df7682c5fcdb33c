// The differentiable functional-map layer: the same maps and mask as core/fmap's double-precision solve, batched
// pairs equal to one at a time, gradients equal to central finite differences (through the solve and through the
// stage-1 loss), and the loss zero exactly for an orthogonal map and its inverse.
#include "core/nn/functional_map_layer.h"

#include <random>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "core/fmap/functional_map.h"

namespace meshae::nn {
namespace {

torch::Tensor ToTensor(const Eigen::MatrixXd& m) {
  torch::Tensor t = torch::empty({m.rows(), m.cols()}, torch::kFloat64);
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    for (Eigen::Index c = 0; c < m.cols(); ++c) t[r][c] = m(r, c);
  }
  return t;
}

Eigen::MatrixXd ToEigen(const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous().to(torch::kFloat64);
  Eigen::MatrixXd m(c.size(0), c.size(1));
  for (int64_t r = 0; r < c.size(0); ++r) {
    for (int64_t j = 0; j < c.size(1); ++j) m(r, j) = c[r][j].item<double>();
  }
  return m;
}

// An ascending spectrum starting at 0, like a mesh's.
Eigen::VectorXd Spectrum(int k, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> step(0.5, 3.0);
  Eigen::VectorXd e(k);
  e(0) = 0;
  for (int i = 1; i < k; ++i) e(i) = e(i - 1) + step(rng);
  return e;
}

Eigen::MatrixXd Random(int rows, int cols, std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = normal(rng);
  return m;
}

TEST(FunctionalMapLayerTest, EqualsTheDoublePrecisionSolveWithTheResolventMask) {
  std::mt19937_64 rng(7);
  const int k = 12, d = 40;
  const Eigen::VectorXd es = Spectrum(k, rng), et = Spectrum(k, rng);
  const Eigen::MatrixXd a = Random(k, d, rng), b = Random(k, d, rng);
  FunctionalMapSolveOptions reference;
  reference.mu = 100;
  reference.mask = LaplacianMaskKind::kResolvent;
  const Eigen::MatrixXd expected = SolveFunctionalMap(a, b, es, et, reference).value();
  const Eigen::MatrixXd expected_mask = LaplacianCommutativityMask(es, et, LaplacianMaskKind::kResolvent).value();

  const torch::Tensor mask = ResolventMask(ToTensor(es).squeeze(1), ToTensor(et).squeeze(1));
  EXPECT_LT((ToEigen(mask) - expected_mask).cwiseAbs().maxCoeff(), 1e-14);
  const torch::Tensor c = SolveFunctionalMapLayer(ToTensor(a), ToTensor(b), mask, {100});
  ASSERT_EQ(c.size(0), k);
  ASSERT_EQ(c.size(1), k);
  EXPECT_LT((ToEigen(c) - expected).cwiseAbs().maxCoeff(), 1e-10 * (1 + expected.cwiseAbs().maxCoeff()));
}

TEST(FunctionalMapLayerTest, ABatchOfPairsEqualsThePairsOneAtATime) {
  torch::manual_seed(3);
  const int64_t pairs = 3, k = 8, d = 20;
  const torch::Tensor a = torch::randn({pairs, k, d}, torch::kFloat64);
  const torch::Tensor b = torch::randn({pairs, k, d}, torch::kFloat64);
  const torch::Tensor es = torch::cumsum(torch::rand({pairs, k}, torch::kFloat64), -1);
  const torch::Tensor et = torch::cumsum(torch::rand({pairs, k}, torch::kFloat64), -1);
  const torch::Tensor batched = SolveFunctionalMapLayer(a, b, ResolventMask(es, et));
  for (int64_t p = 0; p < pairs; ++p) {
    const torch::Tensor one = SolveFunctionalMapLayer(a[p], b[p], ResolventMask(es[p], et[p]));
    EXPECT_LT((batched[p] - one).abs().max().item<double>(), 1e-12) << p;
  }
}

// d(objective)/d(input) by autograd against central differences, entry by entry, for every entry of both inputs.
void ExpectGradientsMatchFiniteDifferences(
    const std::function<torch::Tensor(const torch::Tensor&, const torch::Tensor&)>& objective, torch::Tensor a,
    torch::Tensor b) {
  a = a.clone().requires_grad_(true);
  b = b.clone().requires_grad_(true);
  objective(a, b).backward();
  const torch::Tensor ga = a.grad().clone(), gb = b.grad().clone();
  torch::NoGradGuard no_grad;
  const double h = 1e-6;
  for (auto [input, grad, name] : {std::make_tuple(a, ga, "source"), std::make_tuple(b, gb, "target")}) {
    torch::Tensor flat = input.view(-1);
    const torch::Tensor grad_flat = grad.view(-1);
    double worst = 0;
    for (int64_t i = 0; i < flat.numel(); ++i) {
      const double saved = flat[i].item<double>();
      flat[i] = saved + h;
      const double up = objective(a, b).item<double>();
      flat[i] = saved - h;
      const double down = objective(a, b).item<double>();
      flat[i] = saved;
      const double numeric = (up - down) / (2 * h);
      const double analytic = grad_flat[i].item<double>();
      worst = std::max(worst, std::abs(numeric - analytic) / (1e-6 + std::abs(numeric) + std::abs(analytic)));
    }
    EXPECT_LT(worst, 1e-5) << "the " << name << " coefficients' gradient";
  }
}

TEST(FunctionalMapLayerTest, GradientsThroughTheSolveMatchFiniteDifferences) {
  torch::manual_seed(11);
  const int64_t k = 5, d = 9;
  const torch::Tensor es = torch::cumsum(torch::rand({k}, torch::kFloat64) + 0.5, 0);
  const torch::Tensor et = torch::cumsum(torch::rand({k}, torch::kFloat64) + 0.5, 0);
  const torch::Tensor mask = ResolventMask(es, et);
  const torch::Tensor weights = torch::randn({k, k}, torch::kFloat64);
  ExpectGradientsMatchFiniteDifferences(
      [&](const torch::Tensor& a, const torch::Tensor& b) {
        return (SolveFunctionalMapLayer(a, b, mask, {0.7}) * weights).sum();
      },
      torch::randn({k, d}, torch::kFloat64), torch::randn({k, d}, torch::kFloat64));
}

TEST(FunctionalMapLayerTest, GradientsOfThePairLossMatchFiniteDifferences) {
  torch::manual_seed(5);
  const int64_t k = 4, d = 8;
  const torch::Tensor es = torch::cumsum(torch::rand({k}, torch::kFloat64) + 0.5, 0);
  const torch::Tensor et = torch::cumsum(torch::rand({k}, torch::kFloat64) + 0.5, 0);
  const torch::Tensor m12 = ResolventMask(es, et), m21 = ResolventMask(et, es);
  ExpectGradientsMatchFiniteDifferences(
      [&](const torch::Tensor& a, const torch::Tensor& b) {
        return FunctionalMapPairLoss(SolveFunctionalMapLayer(a, b, m12, {2.0}),
                                     SolveFunctionalMapLayer(b, a, m21, {2.0}));
      },
      torch::randn({k, d}, torch::kFloat64), torch::randn({k, d}, torch::kFloat64));
}

TEST(FunctionalMapLayerTest, ThePairLossIsZeroExactlyForAnOrthogonalMapAndItsInverse) {
  torch::manual_seed(2);
  const torch::Tensor q = std::get<0>(torch::linalg_qr(torch::randn({6, 6}, torch::kFloat64)));
  EXPECT_LT(FunctionalMapPairLoss(q, q.t()).item<double>(), 1e-24);
  const torch::Tensor stretched = q * 1.1;
  // Bijective with its inverse, but not orthogonal: only the orthogonality terms count.
  const double loss = FunctionalMapPairLoss(stretched, torch::linalg_inv(stretched)).item<double>();
  const double expected = 6 * std::pow(1.1 * 1.1 - 1, 2) + 6 * std::pow(1 / (1.1 * 1.1) - 1, 2);
  EXPECT_NEAR(loss, expected, 1e-10);
  EXPECT_NEAR(FunctionalMapPairLoss(stretched, torch::linalg_inv(stretched), 1, 0).item<double>(), 0, 1e-20);
}

}  // namespace
}  // namespace meshae::nn
