#include "core/fmap/map_conversion.h"

#include <numeric>

#include <gtest/gtest.h>

#include "absl/status/status.h"
#include "fmap_test_shapes.h"

namespace meshae {
namespace {

class MapConversionTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    shape_ = new SpectralTestShape(MakeSpectralTestShape(RandomPose(ShapeCategory::kWorm, 7), 1500, 3, 40));
  }
  static void TearDownTestSuite() { delete shape_; }
  static SpectralTestShape* shape_;
};
SpectralTestShape* MapConversionTest::shape_ = nullptr;

std::vector<int> Identity(int64_t n) {
  std::vector<int> id(n);
  std::iota(id.begin(), id.end(), 0);
  return id;
}

TEST_F(MapConversionTest, IdentityPointMapGivesIdentityFunctionalMap) {
  const MeshOperators& ops = shape_->ops;
  const Eigen::MatrixXd C =
      FunctionalMapFromPointMap(Identity(ops.num_vertices()), ops.evecs, ops.evecs, ops.mass, 40, 30).value();
  ASSERT_EQ(C.rows(), 30);
  ASSERT_EQ(C.cols(), 40);
  EXPECT_LT((C - Eigen::MatrixXd::Identity(30, 40)).cwiseAbs().maxCoeff(), 1e-8);
}

TEST_F(MapConversionTest, IdentityFunctionalMapGivesIdentityPointMap) {
  const MeshOperators& ops = shape_->ops;
  for (NearestNeighborBackend backend : {NearestNeighborBackend::kBlasBruteForce, NearestNeighborBackend::kFaissFlat}) {
    NearestNeighborOptions nn;
    nn.backend = backend;
    const std::vector<int> map =
        PointMapFromFunctionalMap(Eigen::MatrixXd::Identity(30, 30), ops.evecs, ops.evecs, nn).value();
    EXPECT_EQ(map, Identity(ops.num_vertices())) << static_cast<int>(backend);
  }
}

TEST_F(MapConversionTest, BadSizesAreInvalidArgument) {
  const MeshOperators& ops = shape_->ops;
  const std::vector<int> id = Identity(ops.num_vertices());
  auto code = [](const auto& s) { return s.status().code(); };
  const auto kInvalid = absl::StatusCode::kInvalidArgument;
  EXPECT_EQ(code(FunctionalMapFromPointMap(id, ops.evecs, ops.evecs, ops.mass, 41, 30)), kInvalid);
  EXPECT_EQ(code(FunctionalMapFromPointMap(id, ops.evecs, ops.evecs, ops.mass, 30, 0)), kInvalid);
  EXPECT_EQ(code(FunctionalMapFromPointMap(std::vector<int>(id.begin(), id.end() - 1), ops.evecs, ops.evecs,
                                           ops.mass, 30, 30)),
            kInvalid);
  std::vector<int> out_of_range = id;
  out_of_range[17] = static_cast<int>(id.size());
  EXPECT_EQ(code(FunctionalMapFromPointMap(out_of_range, ops.evecs, ops.evecs, ops.mass, 30, 30)), kInvalid);
  out_of_range[17] = -1;
  EXPECT_EQ(code(FunctionalMapFromPointMap(out_of_range, ops.evecs, ops.evecs, ops.mass, 30, 30)), kInvalid);
  EXPECT_EQ(code(PointMapFromFunctionalMap(Eigen::MatrixXd::Identity(41, 30), ops.evecs, ops.evecs)), kInvalid);
  EXPECT_EQ(code(PointMapFromFunctionalMap(Eigen::MatrixXd::Identity(30, 41), ops.evecs, ops.evecs)), kInvalid);
  EXPECT_EQ(code(PointMapFromFunctionalMap(Eigen::MatrixXd(0, 0), ops.evecs, ops.evecs)), kInvalid);
}

}  // namespace
}  // namespace meshae
