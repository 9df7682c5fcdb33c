#include "core/spectral/mesh_operators.h"

#include <gtest/gtest.h>

#include "tests/core/spectral/test_shapes.h"

namespace meshae {
namespace {

MeshOperatorOptions SmallOptions() {
  MeshOperatorOptions options;
  options.k_eig = 24;
  return options;
}

TEST(MeshOperatorsTest, ShapesAreConsistent) {
  const TriMesh mesh = testing::MakeLumpyEllipsoid(3);
  MeshOperatorTimings timings;
  absl::StatusOr<MeshOperators> ops = ComputeMeshOperators(mesh, SmallOptions(), &timings);
  ASSERT_TRUE(ops.ok()) << ops.status();
  const int64_t n = mesh.num_vertices();
  EXPECT_EQ(ops->mass.size(), n);
  EXPECT_EQ(ops->L.rows(), n);
  EXPECT_EQ(ops->k(), 24);
  EXPECT_EQ(ops->evecs.rows(), n);
  EXPECT_EQ(ops->grad_x.rows(), n);
  EXPECT_EQ(ops->frames.normals.rows(), n);
  EXPECT_LT(OrthonormalityError(ops->evecs, ops->mass), 1e-8);
  EXPECT_GT(timings.eigensolve, 0);
}

TEST(MeshOperatorsTest, SerializationRoundTripIsBitIdentical) {
  const TriMesh mesh = testing::MakeLumpyEllipsoid(2);
  const MeshOperators ops = ComputeMeshOperators(mesh, SmallOptions()).value();
  const std::string bytes = SerializeMeshOperators(mesh, ops);
  TriMesh decoded_mesh;
  absl::StatusOr<MeshOperators> back = DeserializeMeshOperators(bytes, &decoded_mesh);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(SerializeMeshOperators(decoded_mesh, *back), bytes);
  EXPECT_EQ(decoded_mesh.V, mesh.V);
  EXPECT_EQ(back->evecs, ops.evecs);
  EXPECT_EQ(Eigen::MatrixXd(back->grad_y), Eigen::MatrixXd(ops.grad_y));
}

TEST(MeshOperatorsTest, CorruptBlobsAreRejected) {
  const TriMesh mesh = testing::MakeLumpyEllipsoid(1);
  const std::string bytes = SerializeMeshOperators(mesh, ComputeMeshOperators(mesh, SmallOptions()).value());
  EXPECT_EQ(DeserializeMeshOperators("").status().code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(DeserializeMeshOperators(bytes.substr(0, bytes.size() / 2)).status().code(), absl::StatusCode::kDataLoss);
  for (size_t offset : {size_t{9}, size_t{20}, bytes.size() / 3, bytes.size() - 20}) {
    std::string flipped = bytes;
    flipped[offset] ^= 0x40;
    EXPECT_EQ(DeserializeMeshOperators(flipped).status().code(), absl::StatusCode::kDataLoss) << offset;
  }
}

TEST(MeshOperatorsTest, KeyDependsOnGeometryConnectivityAndOptions) {
  const TriMesh mesh = testing::MakeLumpyEllipsoid(1);
  const MeshOperatorOptions options = SmallOptions();
  TriMesh moved = mesh;
  moved.V(3, 1) += 1e-12;
  TriMesh flipped = mesh;
  std::swap(flipped.F(0, 1), flipped.F(0, 2));
  MeshOperatorOptions more = options;
  more.k_eig = 30;
  MeshOperatorOptions threads = options;
  threads.eigensolver.threads = 2;
  const ContentHash key = MeshOperatorKey(mesh, options);
  EXPECT_NE(key, MeshOperatorKey(moved, options));
  EXPECT_NE(key, MeshOperatorKey(flipped, options));
  EXPECT_NE(key, MeshOperatorKey(mesh, more));
  EXPECT_EQ(key, MeshOperatorKey(mesh, threads));  // thread count does not change the result
}

TEST(MeshOperatorsTest, EmptyMeshIsAnError) {
  EXPECT_EQ(ComputeMeshOperators(TriMesh{}).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace meshae
