#include "core/mesh/normalization.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "core/mesh/primitives.h"

namespace meshae {
namespace {

TriMesh MovedSphere() {
  TriMesh mesh = MakeIcosphere(3, 2.5);
  mesh.V.rowwise() += Eigen::RowVector3d(1.0, -2.0, 3.5);
  return mesh;
}

TEST(NormalizationTest, AnalyticAreaAndCentroid) {
  const TriMesh grid = MakeGrid(6, 4, 3.0, 2.0);
  EXPECT_NEAR(SurfaceArea(grid), 6.0, 1e-12);
  EXPECT_TRUE(AreaWeightedCentroid(grid).isApprox(Eigen::RowVector3d(1.5, 1.0, 0.0), 1e-12));
  // An inscribed icosphere approaches 4 pi r^2 from below.
  const double sphere = SurfaceArea(MakeIcosphere(5, 2.0));
  EXPECT_LT(sphere, 16.0 * M_PI);
  EXPECT_GT(sphere, 0.999 * 16.0 * M_PI);
}

// The centroid is of the surface, not of the vertices: a grid refined on one half keeps its centre.
TEST(NormalizationTest, CentroidIsAreaWeighted) {
  TriMesh coarse = MakeGrid(1, 1, 1.0, 1.0);
  TriMesh fine = MakeGrid(8, 8, 1.0, 1.0);
  fine.V.col(0).array() += 1.0;
  const TriMesh both = ConcatenateMeshes(coarse, fine);  // [0, 2] x [0, 1], most vertices on the right
  EXPECT_TRUE(AreaWeightedCentroid(both).isApprox(Eigen::RowVector3d(1.0, 0.5, 0.0), 1e-12));
  EXPECT_GT(both.V.col(0).mean(), 1.2);
}

TEST(NormalizationTest, NormalizeAreaGivesUnitAreaAndZeroCentroid) {
  TriMesh mesh = MovedSphere();
  const double area = SurfaceArea(mesh);
  absl::StatusOr<SimilarityTransform> t = NormalizeArea(mesh);
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_NEAR(SurfaceArea(mesh), 1.0, 1e-12);
  EXPECT_LT(AreaWeightedCentroid(mesh).norm(), 1e-12);
  EXPECT_NEAR(t->scale, 1.0 / std::sqrt(area), 1e-15);
  EXPECT_TRUE(t->center.isApprox(Eigen::RowVector3d(1.0, -2.0, 3.5), 1e-12));  // the sphere's centre
}

TEST(NormalizationTest, AreaNormalizationLeavesTheMeshAlone) {
  const TriMesh mesh = MovedSphere();
  TriMesh copy = mesh;
  absl::StatusOr<SimilarityTransform> t = AreaNormalization(copy);
  ASSERT_TRUE(t.ok());
  EXPECT_TRUE((copy.V.array() == mesh.V.array()).all());
  TriMesh normalized = mesh;
  ASSERT_TRUE(NormalizeArea(normalized).ok());
  EXPECT_TRUE((normalized.V.array() == t->Apply(mesh.V).array()).all());
}

TEST(NormalizationTest, UndoInvertsApply) {
  const TriMesh mesh = MovedSphere();
  const SimilarityTransform t = *AreaNormalization(mesh);
  const VertexMatrix back = t.Undo(t.Apply(mesh.V));
  EXPECT_LT((back - mesh.V).cwiseAbs().maxCoeff(), 1e-14 * mesh.V.cwiseAbs().maxCoeff());
  const VertexMatrix forth = t.Apply(t.Undo(mesh.V));
  EXPECT_LT((forth - mesh.V).cwiseAbs().maxCoeff(), 1e-13 * mesh.V.cwiseAbs().maxCoeff());
  // The identity transform is exact.
  EXPECT_TRUE((SimilarityTransform{}.Apply(mesh.V).array() == mesh.V.array()).all());
}

TEST(NormalizationTest, ZeroAreaIsRefused) {
  TriMesh collinear;
  collinear.V.resize(4, 3);
  collinear.V << 0, 0, 0, 1, 0, 0, 2, 0, 0, 3, 0, 0;
  collinear.F.resize(2, 3);
  collinear.F << 0, 1, 2, 1, 2, 3;
  TriMesh point = MakeIcosphere(1, 0.0);
  TriMesh no_faces = MakeIcosphere(1);
  no_faces.F.resize(0, 3);
  TriMesh infinite = MakeIcosphere(1);
  infinite.V(0, 0) = std::numeric_limits<double>::infinity();
  for (TriMesh* mesh : {&collinear, &point, &no_faces, &infinite}) {
    const TriMesh before = *mesh;
    const absl::StatusOr<SimilarityTransform> t = NormalizeArea(*mesh);
    EXPECT_EQ(t.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_TRUE((mesh->V.array() == before.V.array()).all());  // untouched on failure
  }
}

TEST(NormalizationTest, BoxNormalizeMapsTheBoxOntoMinusOneOne) {
  const TriMesh mesh = MovedSphere();
  const BoundingBox box = BoundsOf({&mesh.V});
  ASSERT_TRUE(box.valid());
  const VertexMatrix unit = BoxNormalize(mesh.V, box, BoxScaling::kPerAxis);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(unit.col(c).minCoeff(), -1.0, 1e-15);
    EXPECT_NEAR(unit.col(c).maxCoeff(), 1.0, 1e-15);
  }
  // Affine per axis: the box centre maps to 0.
  VertexMatrix centre(1, 3);
  centre.row(0) = (box.min + box.max) / 2;
  EXPECT_LT(BoxNormalize(centre, box, BoxScaling::kPerAxis).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(NormalizationTest, BoxOfACollectionCoversEveryShape) {
  const TriMesh a = MovedSphere();
  const TriMesh b = MakeGrid(3, 3, 10.0, 0.5);
  const BoundingBox box = BoundsOf({&a.V, &b.V});
  for (const TriMesh* mesh : {&a, &b}) {
    for (BoxScaling scaling : {BoxScaling::kUniform, BoxScaling::kPerAxis}) {
      const VertexMatrix unit = BoxNormalize(mesh->V, box, scaling);
      EXPECT_GE(unit.minCoeff(), -1.0 - 1e-15);
      EXPECT_LE(unit.maxCoeff(), 1.0 + 1e-15);
    }
    const VertexMatrix unit = BoxNormalize(mesh->V, box);
    EXPECT_GE(unit.minCoeff(), -1.0 - 1e-15);
    EXPECT_LE(unit.maxCoeff(), 1.0 + 1e-15);
  }
  EXPECT_EQ(box.min(0), std::min(a.V.col(0).minCoeff(), b.V.col(0).minCoeff()));
  EXPECT_EQ(box.max(0), std::max(a.V.col(0).maxCoeff(), b.V.col(0).maxCoeff()));
}

TEST(NormalizationTest, FlatAxisMapsToZero) {
  const TriMesh grid = MakeGrid(2, 2, 4.0, 2.0);  // z = 0 everywhere
  const VertexMatrix unit = BoxNormalize(grid.V, BoundsOf({&grid.V}), BoxScaling::kPerAxis);
  EXPECT_TRUE(unit.col(2).isZero(0.0));
  EXPECT_EQ(unit.col(0).minCoeff(), -1.0);
  EXPECT_EQ(unit.col(0).maxCoeff(), 1.0);
}

TEST(NormalizationTest, UniformBoxKeepsProportions) {
  const TriMesh grid = MakeGrid(3, 3, 4.0, 2.0);  // 4 by 2, z = 0
  const BoundingBox box = BoundsOf({&grid.V});
  const VertexMatrix unit = BoxNormalize(grid.V, box);
  // The longest axis spans [-1, 1]; the shorter one keeps its ratio and is centred.
  EXPECT_DOUBLE_EQ(unit.col(0).minCoeff(), -1.0);
  EXPECT_DOUBLE_EQ(unit.col(0).maxCoeff(), 1.0);
  EXPECT_DOUBLE_EQ(unit.col(1).minCoeff(), -0.5);
  EXPECT_DOUBLE_EQ(unit.col(1).maxCoeff(), 0.5);
  EXPECT_TRUE(unit.col(2).isZero(0.0));
  // Distances scale by one factor: 1 / (largest half-extent) = 1 / 2.
  const double d = (grid.V.row(0) - grid.V.row(grid.V.rows() - 1)).norm();
  const double du = (unit.row(0) - unit.row(unit.rows() - 1)).norm();
  EXPECT_NEAR(du, d / 2.0, 1e-14);
}

TEST(NormalizationTest, DegenerateBoxMapsToZero) {
  VertexMatrix point(2, 3);
  point << 1, 2, 3, 1, 2, 3;
  const BoundingBox box = BoundsOf({&point});
  EXPECT_TRUE(BoxNormalize(point, box).isZero(0.0));
  EXPECT_TRUE(BoxNormalize(point, box, BoxScaling::kPerAxis).isZero(0.0));
}

TEST(NormalizationTest, EmptyBoxIsInvalid) {
  BoundingBox box;
  EXPECT_FALSE(box.valid());
  box.Extend(VertexMatrix(0, 3));
  EXPECT_FALSE(box.valid());
  box.Extend(MakeIcosphere(0).V);
  EXPECT_TRUE(box.valid());
}

}  // namespace
}  // namespace meshae
