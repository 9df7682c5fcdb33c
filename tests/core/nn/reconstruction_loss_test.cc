// ReconstructionLoss, DistanceLoss and SquaredDistanceLoss: values and gradients against the definitions written
// with torch::cdist and autograd in double, the invariances of L2 (translation, rotation), the same subset for both
// matrices, the sum reduction, and finite gradients for coincident vertices (FAUST_r's truth repeats vertices).
#include "core/nn/reconstruction_loss.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace meshae::nn {
namespace {

// The Euclidean form, as the tests below the squared-form ones exercise it.
torch::Tensor ReconstructionLoss(const torch::Tensor& predicted, const torch::Tensor& target, double weight,
                                 int max_vertices, std::mt19937_64* generator,
                                 DistanceLossForm form = DistanceLossForm::kEuclidean,
                                 LossReduction reduction = LossReduction::kMean) {
  ReconstructionLossOptions options;
  options.distance_weight = weight;
  options.max_vertices = max_vertices;
  options.form = form;
  options.reduction = reduction;
  return nn::ReconstructionLoss(predicted, target, options, generator);
}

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

// The paper's D_ij = ||x_i - x_j||^2, written as an m x m matrix.
torch::Tensor SquaredDistances(const torch::Tensor& x) { return torch::cdist(x, x).pow(2); }

TEST(ReconstructionLossTest, SquaredDistanceLossIsTheMeanOverEveryPair) {
  // Far from the origin (the closed form centres both sets) and at several sizes, down to two points.
  for (int64_t m : {int64_t{2}, int64_t{7}, int64_t{300}, int64_t{2000}}) {
    const torch::Tensor target = RandomPoints(m, 11) + 40.0;
    const torch::Tensor predicted = 1.02 * target + 0.03 * RandomPoints(m, 12);
    const auto t = target.to(torch::kFloat64), p = predicted.to(torch::kFloat64);
    const double reference = (SquaredDistances(t) - SquaredDistances(p)).pow(2).mean().item<double>();
    EXPECT_GT(reference, 0) << m;
    EXPECT_NEAR(SquaredDistanceLoss(predicted, target).item<double>(), reference, 1e-4 * reference) << m;
  }
  EXPECT_EQ(SquaredDistanceLoss(torch::zeros({0, 3}), torch::zeros({0, 3})).item<double>(), 0.0);
}

TEST(ReconstructionLossTest, SquaredDistanceLossOfAGoodFitIsAccurate) {
  // The fit of a trained model: errors 1e-4 of the size. The loss is ~1e-8 of each moment it is built from; the
  // closed form must still agree with the pairwise definition (no cancellation between its terms).
  const torch::Tensor target = RandomPoints(1000, 13);
  const torch::Tensor predicted = target + 1e-4 * RandomPoints(1000, 14);
  const auto t = target.to(torch::kFloat64), p = predicted.to(torch::kFloat64);
  const double reference = (SquaredDistances(t) - SquaredDistances(p)).pow(2).mean().item<double>();
  EXPECT_NEAR(SquaredDistanceLoss(p, t).item<double>(), reference, 1e-6 * reference);
  EXPECT_NEAR(SquaredDistanceLoss(target.clone(), target).item<double>(), 0.0, 1e-20);
  // A rotated fit: E is as large as the shape and the moments cancel to the small loss of the noise.
  const double angle = 0.9;
  const torch::Tensor rotation = torch::tensor({{std::cos(angle), 0.0, std::sin(angle)},
                                                {0.0, 1.0, 0.0},
                                                {-std::sin(angle), 0.0, std::cos(angle)}}, torch::kFloat64);
  const torch::Tensor turned = torch::mm(t, rotation) + 1e-4 * RandomPoints(1000, 18).to(torch::kFloat64);
  const double turned_reference = (SquaredDistances(t) - SquaredDistances(turned)).pow(2).mean().item<double>();
  EXPECT_NEAR(SquaredDistanceLoss(turned, t).item<double>(), turned_reference, 1e-4 * turned_reference);
}

TEST(ReconstructionLossTest, TheSquaredFormUsesEveryPairAtAnySizeAndSumsScaleToAllPairs) {
  const torch::Tensor target = RandomPoints(600, 19);
  const torch::Tensor predicted = 1.05 * target + 0.01 * RandomPoints(600, 20);
  std::mt19937_64 generator(3);
  // max_vertices below the size: the squared form ignores it (exact, so no subset is drawn).
  const double capped =
      ReconstructionLoss(predicted, target, 1, 50, &generator, DistanceLossForm::kSquared).item<double>();
  const double full =
      ReconstructionLoss(predicted, target, 1, 20000, nullptr, DistanceLossForm::kSquared).item<double>();
  EXPECT_DOUBLE_EQ(capped, full);
  // The Euclidean form's subset, summed: its mean scaled to all 600^2 pairs estimates the full sum.
  const double l1_sum = ReconstructionLoss(predicted, target, 0, 20000, nullptr, DistanceLossForm::kEuclidean,
                                           LossReduction::kSum).item<double>();
  const double full_sum = ReconstructionLoss(predicted, target, 1, 20000, nullptr, DistanceLossForm::kEuclidean,
                                             LossReduction::kSum).item<double>() - l1_sum;
  double sampled = 0;
  for (int i = 0; i < 20; ++i) {
    sampled += ReconstructionLoss(predicted, target, 1, 100, &generator, DistanceLossForm::kEuclidean,
                                  LossReduction::kSum).item<double>() - l1_sum;
  }
  EXPECT_NEAR(sampled / 20, full_sum, 0.2 * full_sum);
}

TEST(ReconstructionLossTest, SquaredFormGradientsMatchTheDefinitionInDouble) {
  const torch::Tensor target = RandomPoints(400, 15) + 3.0;
  const torch::Tensor start = target + 0.1 * RandomPoints(400, 16);
  for (LossReduction reduction : {LossReduction::kMean, LossReduction::kSum}) {
    torch::Tensor predicted = start.clone().requires_grad_(true);
    torch::Tensor loss = ReconstructionLoss(predicted, target, 10.0, 20000, nullptr, DistanceLossForm::kSquared,
                                            reduction);
    loss.backward();
    const torch::Tensor t = target.to(torch::kFloat64);
    torch::Tensor p = start.to(torch::kFloat64).requires_grad_(true);
    const torch::Tensor gap2 = (SquaredDistances(t) - SquaredDistances(p)).pow(2);
    const torch::Tensor l1 = (p - t).pow(2).sum(1);
    torch::Tensor reference = reduction == LossReduction::kSum ? l1.sum() + 10.0 * gap2.sum()
                                                               : l1.mean() + 10.0 * gap2.mean();
    reference.backward();
    EXPECT_NEAR(loss.item<double>(), reference.item<double>(), 1e-5 * reference.item<double>());
    const torch::Tensor gap = predicted.grad().to(torch::kFloat64) - p.grad();
    EXPECT_LT(gap.abs().max().item<double>(), 1e-4 * p.grad().abs().max().item<double>());
  }
}

TEST(ReconstructionLossTest, SumReductionScalesEachTermByItsCount) {
  const torch::Tensor target = RandomPoints(50, 17);
  const torch::Tensor predicted = target * 1.1 + 0.01;
  for (DistanceLossForm form : {DistanceLossForm::kSquared, DistanceLossForm::kEuclidean}) {
    const double l1_mean = ReconstructionLoss(predicted, target, 0, 20000, nullptr, form).item<double>();
    const double l1_sum =
        ReconstructionLoss(predicted, target, 0, 20000, nullptr, form, LossReduction::kSum).item<double>();
    EXPECT_NEAR(l1_sum, 50 * l1_mean, 1e-4 * l1_sum);
    const double l2_mean = ReconstructionLoss(predicted, target, 1, 20000, nullptr, form).item<double>() - l1_mean;
    const double l2_sum =
        ReconstructionLoss(predicted, target, 1, 20000, nullptr, form, LossReduction::kSum).item<double>() - l1_sum;
    EXPECT_NEAR(l2_sum, 2500 * l2_mean, 1e-3 * l2_sum) << DistanceLossFormName(form);
  }
}

TEST(ReconstructionLossTest, LossSettingsParseAndNameEachOther) {
  for (DistanceLossForm form : {DistanceLossForm::kSquared, DistanceLossForm::kEuclidean}) {
    EXPECT_EQ(ParseDistanceLossForm(DistanceLossFormName(form)).value(), form);
  }
  for (LossReduction reduction : {LossReduction::kMean, LossReduction::kSum}) {
    EXPECT_EQ(ParseLossReduction(LossReductionName(reduction)).value(), reduction);
  }
  EXPECT_FALSE(ParseDistanceLossForm("cubed").ok());
  EXPECT_FALSE(ParseLossReduction("").ok());
  EXPECT_NE(ParseLossReduction(std::string(100, 'x')).status().message().find("..."), std::string::npos);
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
  const double squared =
      ReconstructionLoss(moved, target, 10, 20000, nullptr, DistanceLossForm::kSquared).item<double>();
  EXPECT_NEAR(squared, l1, 1e-5 * l1);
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
  EXPECT_LT(ReconstructionLoss(target.clone(), target, 10, 50, &generator, DistanceLossForm::kSquared).item<double>(),
            1e-10);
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
  torch::Tensor again = predicted.detach().clone().requires_grad_(true);
  ReconstructionLoss(again, target, 10, 20000, nullptr, DistanceLossForm::kSquared).backward();
  EXPECT_TRUE(torch::isfinite(again.grad()).all().item<bool>());
}

}  // namespace
}  // namespace meshae::nn
