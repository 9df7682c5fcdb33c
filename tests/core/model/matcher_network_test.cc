// The learned matcher's network and loss: its checks, the loss of several shapes as the mean over their pairs,
// and a few Adam steps lowering the loss of a pair of shapes of different connectivity (it learns, with no labels).
#include "core/model/matcher_network.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "core/mesh/normalization.h"
#include "core/mesh/primitives.h"
#include "core/nn/functional_map_layer.h"
#include "tests/core/spectral/test_shapes.h"

namespace meshae {
namespace {

MatcherConfig TinyConfig() {
  MatcherConfig c;
  c.k = 10;
  c.k_eig = 24;
  c.wks_energies = 16;
  c.width = 16;
  c.blocks = 1;
  c.features = 16;
  c.dropout = false;
  c.seed = 3;
  return c;
}

MatcherShape Prepare(const TriMesh& mesh, const MatcherConfig& config) {
  MeshOperatorOptions options;
  options.k_eig = config.k_eig;
  const MeshOperators ops = ComputeMeshOperators(mesh, options).value();
  return PrepareMatcherShape(mesh, ops, config).value();
}

// A bent, stretched copy of the lumpy ellipsoid at another resolution: another connectivity, nearly isometric.
TriMesh Bent(int subdivisions) {
  TriMesh m = testing::MakeLumpyEllipsoid(subdivisions);
  for (int64_t v = 0; v < m.num_vertices(); ++v) {
    const double x = m.V(v, 0);
    m.V(v, 1) += 0.15 * x * x;
  }
  return m;
}

// `steps` unlabelled Adam steps on the pair; returns the loss of the first step and of the last.
std::pair<double, double> TrainPair(MatcherNetwork& network, const MatcherShape& a, const MatcherShape& b, int steps,
                                    double learning_rate) {
  network->train();
  torch::optim::Adam adam(network->parameters(), torch::optim::AdamOptions(learning_rate));
  double first = 0, last = 0;
  for (int step = 0; step < steps; ++step) {
    adam.zero_grad();
    const torch::Tensor loss = MatcherLoss(network, {&a, &b});
    loss.backward();
    adam.step();
    if (step == 0) first = loss.item<double>();
    last = loss.item<double>();
  }
  return {first, last};
}

TEST(MatcherNetworkTest, ConfigAndShapeChecks) {
  MatcherConfig bad = TinyConfig();
  bad.features = 0;
  EXPECT_TRUE(absl::IsInvalidArgument(CheckMatcherConfig(bad)));
  bad = TinyConfig();
  bad.dropout_probability = 1;
  EXPECT_TRUE(absl::IsInvalidArgument(CheckMatcherConfig(bad)));
  MeshOperatorOptions few;
  few.k_eig = 8;
  const TriMesh sphere = MakeIcosphere(2);
  const MeshOperators ops = ComputeMeshOperators(sphere, few).value();
  EXPECT_TRUE(absl::IsInvalidArgument(PrepareMatcherShape(sphere, ops, TinyConfig()).status()));
}

TEST(MatcherNetworkTest, TheLossOfSeveralShapesIsTheMeanOverTheirPairs) {
  const MatcherConfig config = TinyConfig();
  const MatcherShape a = Prepare(testing::MakeLumpyEllipsoid(2), config);
  const MatcherShape b = Prepare(Bent(3), config);
  const MatcherShape c = Prepare(Bent(2), config);
  MatcherNetwork network(config);
  network->eval();
  torch::NoGradGuard no_grad;
  const double all = MatcherLoss(network, {&a, &b, &c}).item<double>();
  const double ab = MatcherLoss(network, {&a, &b}).item<double>();
  const double ac = MatcherLoss(network, {&a, &c}).item<double>();
  const double bc = MatcherLoss(network, {&b, &c}).item<double>();
  EXPECT_NEAR(all, (ab + ac + bc) / 3, 1e-4 * all);
  EXPECT_GT(all, 0);
  const torch::Tensor features = network->forward(a);
  EXPECT_EQ(features.size(0), a.ops.num_vertices());
  EXPECT_EQ(features.size(1), config.features);
  EXPECT_EQ(network->SpectralCoefficients(a).size(0), config.k);
}

TEST(MatcherNetworkTest, AFewStepsWithoutLabelsLowerTheLoss) {
  const MatcherConfig config = TinyConfig();
  const MatcherShape a = Prepare(testing::MakeLumpyEllipsoid(3), config);
  const MatcherShape b = Prepare(Bent(2), config);
  MatcherNetwork network(config);
  const auto [first, last] = TrainPair(network, a, b, 150, 1e-2);
  EXPECT_TRUE(std::isfinite(last));
  EXPECT_LT(last, 0.85 * first) << "first " << first << ", last " << last;
}

// An exploration, not a check (docs/results.md, "Stage 1"): how far 400 unlabelled Adam steps take the loss of a
// pair, with mu 100 or 1, in file coordinates or area-normalised. Run with --gtest_also_run_disabled_tests.
TEST(MatcherNetworkTest, DISABLED_FeatureScaleExploration) {
  for (const double mu : {100.0, 1.0}) {
    for (const bool unit_area : {false, true}) {
      MatcherConfig config = TinyConfig();
      config.width = 32;
      config.blocks = 2;
      config.features = 32;
      config.mu = mu;
      const auto prepare = [&](TriMesh mesh) {
        if (unit_area) (void)NormalizeArea(mesh);
        return Prepare(mesh, config);
      };
      const MatcherShape a = prepare(testing::MakeLumpyEllipsoid(3));
      const MatcherShape b = prepare(Bent(2));
      MatcherNetwork network(config);
      const auto [first, last] = TrainPair(network, a, b, 400, 1e-3);
      std::printf("mu %g, %s: loss %.3f -> %.3f\n", mu, unit_area ? "unit area" : "file coordinates", first, last);
    }
  }
}

}  // namespace
}  // namespace meshae
