// ReconstructionLoss and DistanceLoss: values and gradients against the definition written with torch::cdist and
// autograd in double, the invariances of L2 (translation, rotation), the same subset for both matrices, and
// finite gradients for coincident vertices (FAUST_r's truth repeats vertices).
#include "core/nn/reconstruction_loss.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace meshae::nn {
namespace {

torch::Tensor RandomPoints(int64_t n, uint64_t seed) {
  torch::manual_seed(seed);
  return torch::rand({n, 3}, torch::kFloat32) * 2.0 - 1.0;
}

// L2 with distances from torch::cdist, everything in double: the definition, written the obvious way.
torch::Tensor ReferenceLoss(const torch::Tensor& predicted, const torch::Tensor& target, double weight) {
  const torch::Tensor l1 = (predicted - target).pow(2).sum(1).mean();
  const torch::Tensor l2 = (torch::cdist(target, target) - torch::cdist(predicted, predicted)).pow(2).mean();
  return l1 + weight * l2;
}

TEST(ReconstructionLossTest, DistanceLossIsTheMeanSquaredDistanceGap) {
  // Away from the origin (the centring matters) and over several row blocks (m^2 > a block's million pairs).
  for (int64_t m : {int64_t{60}, int64_t{1500}}) {
    const torch::Tensor target = RandomPoints(m, 1) + 5.0;
    const torch::Tensor predicted = target + 0.05 * RandomPoints(m, 2);
    const auto t = target.to(torch::kFloat64), p = predicted.to(torch::kFloat64);
    const double reference = (torch::cdist(t, t) - torch::cdist(p, p)).pow(2).mean().item<double>();
    EXPECT_NEAR(DistanceLoss(predicted, target).item<double>(), reference, 1e-4 * reference) << m;
  }
  EXPECT_EQ(DistanceLoss(torch::zeros({0, 3}), torch::zeros({0, 3})).item<double>(), 0.0);
}

TEST(ReconstructionLossTest, GradientsMatchTheDefinitionInDouble) {
  const torch::Tensor target = RandomPoints(1100, 2);  // two row blocks
  const torch::Tensor start = target + 0.1 * RandomPoints(1100, 3);
  for (double weight : {0.0, 10.0}) {
    torch::Tensor predicted = start.clone().requires_grad_(true);
    torch::Tensor loss = ReconstructionLoss(predicted, target, weight, 20000, nullptr);
    loss.backward();
    torch::Tensor reference_predicted = start.to(torch::kFloat64).requires_grad_(true);
    torch::Tensor reference = ReferenceLoss(reference_predicted, target.to(torch::kFloat64), weight);
    reference.backward();
    EXPECT_NEAR(loss.item<double>(), reference.item<double>(), 1e-5 * reference.item<double>()) << weight;
    const torch::Tensor gap = predicted.grad().to(torch::kFloat64) - reference_predicted.grad();
    EXPECT_LT(gap.abs().max().item<double>(), 1e-4 * reference_predicted.grad().abs().max().item<double>())
        << weight;
  }
}

TEST(ReconstructionLossTest, DistanceTermIgnoresRigidMotionsAndSeesScale) {
  const torch::Tensor target = RandomPoints(30, 4);
  const double angle = 0.7;
  const torch::Tensor rotation = torch::tensor({{std::cos(angle), -std::sin(angle), 0.0},
                                                {std::sin(angle), std::cos(angle), 0.0},
                                                {0.0, 0.0, 1.0}}, torch::kFloat32);
  const torch::Tensor moved = torch::mm(target, rotation) + torch::tensor({0.5, -2.0, 1.0});
  const double l1 = ReconstructionLoss(moved, target, 0, 20000, nullptr).item<double>();
  const double both = ReconstructionLoss(moved, target, 10, 20000, nullptr).item<double>();
  EXPECT_GT(l1, 1.0);
  EXPECT_NEAR(both, l1, 1e-5 * l1);  // L2 = 0 for a rigid motion
  // Twice the size: every distance doubles, so L2 = mean of d^2 over all pairs.
  const torch::Tensor doubled = 2 * (target - target.mean(0, true)) + target.mean(0, true);
  const double with_distances = ReconstructionLoss(doubled, target, 1, 20000, nullptr).item<double>();
  const double without = ReconstructionLoss(doubled, target, 0, 20000, nullptr).item<double>();
  const double mean_squared_distance = torch::cdist(target, target).pow(2).mean().item<double>();
  EXPECT_NEAR(with_distances - without, mean_squared_distance, 1e-4 * mean_squared_distance);
}

TEST(ReconstructionLossTest, BothDistanceMatricesUseTheSameSubset) {
  const torch::Tensor target = RandomPoints(500, 5);
  std::mt19937_64 generator(7);
  // A perfect reconstruction scores 0 only when both matrices index the same vertices.
  EXPECT_LT(ReconstructionLoss(target.clone(), target, 10, 50, &generator).item<double>(), 1e-10);
  // A subset of 50 of 500 vertices estimates the full L2 of an imperfect one, neither 0 nor far from it.
  const torch::Tensor predicted = 1.1 * target;
  const double full = ReconstructionLoss(predicted, target, 10, 20000, nullptr).item<double>();
  double subsets = 0;
  for (int i = 0; i < 20; ++i) subsets += ReconstructionLoss(predicted, target, 10, 50, &generator).item<double>();
  EXPECT_NEAR(subsets / 20, full, 0.2 * full);
}

TEST(ReconstructionLossTest, CoincidentVerticesGiveFiniteGradients) {
  torch::Tensor target = RandomPoints(20, 6);
  target.index_put_({5}, target[4]);  // two template vertices with one truth vertex, as FAUST_r's maps give
  torch::Tensor predicted = target.clone();
  predicted.index_put_({7}, predicted[6]);
  predicted.requires_grad_(true);
  ReconstructionLoss(predicted, target, 10, 20000, nullptr).backward();
  EXPECT_TRUE(torch::isfinite(predicted.grad()).all().item<bool>());
}

}  // namespace
}  // namespace meshae::nn
