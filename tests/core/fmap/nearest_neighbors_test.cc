#include "core/fmap/nearest_neighbors.h"

#include <gtest/gtest.h>

#include "absl/status/status.h"

namespace meshae {
namespace {

std::vector<int> Naive(const Eigen::MatrixXd& points, const Eigen::MatrixXd& queries) {
  std::vector<int> out(queries.rows());
  for (Eigen::Index q = 0; q < queries.rows(); ++q) {
    Eigen::Index best;
    (points.rowwise() - queries.row(q)).rowwise().squaredNorm().minCoeff(&best);
    out[q] = static_cast<int>(best);
  }
  return out;
}

TEST(NearestNeighborsTest, BackendsMatchNaiveSearch) {
  const Eigen::MatrixXd points = Eigen::MatrixXd::Random(700, 17);
  const Eigen::MatrixXd queries = Eigen::MatrixXd::Random(333, 17);
  const std::vector<int> expected = Naive(points, queries);
  NearestNeighborOptions brute;
  brute.block_bytes = 8 * 700 * 50;  // several blocks, the last one partial
  EXPECT_EQ(NearestNeighbors(points, queries, brute).value(), expected);
  NearestNeighborOptions faiss;
  faiss.backend = NearestNeighborBackend::kFaissFlat;
  EXPECT_EQ(NearestNeighbors(points, queries, faiss).value(), expected);
}

TEST(NearestNeighborsTest, ErrorsNameTheProblem) {
  for (NearestNeighborBackend backend : {NearestNeighborBackend::kBlasBruteForce, NearestNeighborBackend::kFaissFlat}) {
    NearestNeighborOptions options;
    options.backend = backend;
    auto index = MakeNearestNeighborIndex(options);
    EXPECT_EQ(index->Query(Eigen::MatrixXd::Zero(2, 3)).status().code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_EQ(index->Build(Eigen::MatrixXd(0, 3)).code(), absl::StatusCode::kInvalidArgument);
    ASSERT_TRUE(index->Build(Eigen::MatrixXd::Random(5, 3)).ok());
    EXPECT_EQ(index->Query(Eigen::MatrixXd::Zero(2, 4)).status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(index->Query(Eigen::MatrixXd::Zero(0, 3)).value().size(), 0u);
  }
}

}  // namespace
}  // namespace meshae
