#include "core/fmap/sampling.h"

#include <set>

#include <gtest/gtest.h>

#include "absl/status/status.h"

namespace meshae {
namespace {

TEST(FarthestPointSamplingTest, PicksDistinctWellSpreadVertices) {
  // A line of 11 points: from vertex 0 the farthest is 10, then the middle 5.
  VertexMatrix V = VertexMatrix::Zero(11, 3);
  for (int i = 0; i < 11; ++i) V(i, 0) = i;
  const std::vector<int> samples = FarthestPointSampling(V, 3).value();
  EXPECT_EQ(samples, (std::vector<int>{0, 10, 5}));
  const std::vector<int> all = FarthestPointSampling(V, 11, 4).value();
  EXPECT_EQ(all.front(), 4);
  EXPECT_EQ(std::set<int>(all.begin(), all.end()).size(), 11u);
}

TEST(FarthestPointSamplingTest, WeightsAreVoronoiMasses) {
  VertexMatrix V = VertexMatrix::Zero(11, 3);
  for (int i = 0; i < 11; ++i) V(i, 0) = i;
  const WeightedSamples w = FarthestPointSamplingWithWeights(V, Eigen::VectorXd::Ones(11), 3).value();
  EXPECT_EQ(w.vertices, (std::vector<int>{0, 10, 5}));
  // Cells: {0, 1, 2} nearest to 0, {8, 9, 10} to 10, {3..7} to 5.
  ASSERT_EQ(w.weights.size(), 3);
  EXPECT_DOUBLE_EQ(w.weights.sum(), 11.0);
  EXPECT_DOUBLE_EQ(w.weights[0], 3.0);
  EXPECT_DOUBLE_EQ(w.weights[1], 3.0);
  EXPECT_DOUBLE_EQ(w.weights[2], 5.0);
  EXPECT_EQ(FarthestPointSamplingWithWeights(V, Eigen::VectorXd::Ones(10), 3).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(FarthestPointSamplingTest, BadArgumentsAreInvalidArgument) {
  const VertexMatrix V = VertexMatrix::Random(5, 3);
  EXPECT_EQ(FarthestPointSampling(V, 0).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FarthestPointSampling(V, 6).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FarthestPointSampling(V, 2, 5).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace meshae
