#include "core/data/sphere_tessellation.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "core/data/triangle_quality.h"
#include "core/mesh/primitives.h"
#include "core/mesh/validation.h"

namespace meshae {
namespace {

using Eigen::Vector3d;
using Face = std::array<int, 3>;

std::vector<Vector3d> Rows(const VertexMatrix& V) {
  std::vector<Vector3d> out(V.rows());
  for (int64_t i = 0; i < V.rows(); ++i) out[i] = V.row(i).transpose();
  return out;
}

TriMesh ToMesh(const std::vector<Vector3d>& points, const std::vector<Face>& faces) {
  TriMesh mesh;
  mesh.V.resize(static_cast<int64_t>(points.size()), 3);
  for (size_t i = 0; i < points.size(); ++i) mesh.V.row(i) = points[i].transpose();
  mesh.F.resize(static_cast<int64_t>(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f) mesh.F.row(f) << faces[f][0], faces[f][1], faces[f][2];
  return mesh;
}

// Sum of the two angles opposite each interior edge, at most pi everywhere when the mesh is Delaunay.
double LargestOppositeAngleSum(const std::vector<Vector3d>& X, const std::vector<Face>& faces) {
  std::map<std::pair<int, int>, std::vector<double>> opposite;
  for (const Face& t : faces) {
    for (int c = 0; c < 3; ++c) {
      const int a = t[c], b = t[(c + 1) % 3], apex = t[(c + 2) % 3];
      const Vector3d u = X[a] - X[apex], v = X[b] - X[apex];
      opposite[{std::min(a, b), std::max(a, b)}].push_back(std::atan2(u.cross(v).norm(), u.dot(v)));
    }
  }
  double largest = 0.0;
  for (const auto& [edge, angles] : opposite) {
    if (angles.size() == 2) largest = std::max(largest, angles[0] + angles[1]);
  }
  return largest;
}

TEST(SphereHullTrianglesTest, IcosphereVerticesGiveAClosedOutwardTriangulation) {
  const std::vector<Vector3d> points = Rows(MakeIcosphere(3).V);
  absl::StatusOr<std::vector<Face>> faces = SphereHullTriangles(points);
  ASSERT_TRUE(faces.ok()) << faces.status();
  EXPECT_EQ(faces->size(), 2 * points.size() - 4);  // Euler: F = 2V - 4 for a closed genus-0 triangulation
  std::set<int> used;
  for (const Face& t : *faces) {
    const Vector3d normal = (points[t[1]] - points[t[0]]).cross(points[t[2]] - points[t[0]]);
    EXPECT_GT(normal.dot(points[t[0]] + points[t[1]] + points[t[2]]), 0.0);
    used.insert(t.begin(), t.end());
  }
  EXPECT_EQ(used.size(), points.size());
  EXPECT_TRUE(ValidateMesh(ToMesh(points, *faces), ValidationPolicy::Strict()).ok());
}

TEST(SphereHullTrianglesTest, ADuplicatePointIsLeftOutInsteadOfBreakingTheHull) {
  std::vector<Vector3d> points = Rows(MakeIcosphere(2).V);
  points.push_back(points[5]);
  absl::StatusOr<std::vector<Face>> faces = SphereHullTriangles(points);
  ASSERT_TRUE(faces.ok()) << faces.status();
  int uses_of_5 = 0, uses_of_copy = 0;
  for (const Face& t : *faces) {
    for (int v : t) {
      uses_of_5 += v == 5;
      uses_of_copy += v == static_cast<int>(points.size()) - 1;
    }
  }
  EXPECT_EQ(uses_of_5 * uses_of_copy, 0);  // one of the two copies is in no triangle
  EXPECT_GT(uses_of_5 + uses_of_copy, 0);
}

TEST(FlipTowardsDelaunayTest, RestoresADelaunayMeshAfterAFlip) {
  const TriMesh sphere = MakeIcosphere(2);
  const std::vector<Vector3d> X = Rows(sphere.V);
  std::vector<Face> faces(sphere.num_faces());
  for (int64_t f = 0; f < sphere.num_faces(); ++f) faces[f] = {sphere.F(f, 0), sphere.F(f, 1), sphere.F(f, 2)};
  EXPECT_EQ(FlipTowardsDelaunay(X, faces), 0);

  // Flip the edge shared by face 0 and its neighbour by hand: the result is a valid but non-Delaunay mesh.
  const int i = faces[0][0], j = faces[0][1], k = faces[0][2];
  int g = -1, l = -1;
  for (size_t f = 1; f < faces.size() && g < 0; ++f) {
    for (int c = 0; c < 3; ++c) {
      if (faces[f][c] == j && faces[f][(c + 1) % 3] == i) {
        g = static_cast<int>(f);
        l = faces[f][(c + 2) % 3];
      }
    }
  }
  ASSERT_GE(g, 0);
  faces[0] = {k, i, l};
  faces[g] = {l, j, k};
  ASSERT_TRUE(ValidateMesh(ToMesh(X, faces), ValidationPolicy::Strict()).ok());
  ASSERT_GT(LargestOppositeAngleSum(X, faces), M_PI + 1e-6);

  EXPECT_GE(FlipTowardsDelaunay(X, faces), 1);
  EXPECT_LE(LargestOppositeAngleSum(X, faces), M_PI + 1e-9);
  EXPECT_TRUE(ValidateMesh(ToMesh(X, faces), ValidationPolicy::Strict()).ok());
}

TEST(TessellateSphereMapTest, IdentityMapGivesAWellShapedSphere) {
  absl::StatusOr<SphereTessellation> t =
      TessellateSphereMap([](const Vector3d& u) { return u; }, 1500, /*seed=*/3);
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->mesh.num_vertices(), 1500);
  EXPECT_EQ(t->mesh.num_faces(), 2 * 1500 - 4);
  EXPECT_TRUE(ValidateMesh(t->mesh, ValidationPolicy::Strict()).ok());
  EXPECT_EQ(t->mesh.V, t->sphere_points);
  for (int64_t v = 0; v < t->mesh.num_vertices(); ++v) EXPECT_NEAR(t->sphere_points.row(v).norm(), 1.0, 1e-12);
  const TriangleQuality q = MeasureTriangleQuality(t->mesh);
  EXPECT_GT(q.min_angle_deg, 25.0) << FormatTriangleQuality(q);
}

TEST(TessellateSphereMapTest, StretchedMapStillGivesWellShapedEvenTriangles) {
  // A 4:1 ellipsoid: sphere-Delaunay triangles would be 4:1 slivers near the equator, and an even sample of the
  // sphere would leave the poles' surroundings sparse. Relaxing and flipping on the surface fixes both.
  const auto ellipsoid = [](const Vector3d& u) { return Vector3d(4.0 * u.x(), u.y(), u.z()); };
  absl::StatusOr<SphereTessellation> t = TessellateSphereMap(ellipsoid, 2000, /*seed=*/5);
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_TRUE(ValidateMesh(t->mesh, ValidationPolicy::Strict()).ok());
  const TriangleQuality q = MeasureTriangleQuality(t->mesh);
  EXPECT_GT(q.min_angle_deg, 20.0) << FormatTriangleQuality(q);
  EXPECT_GT(q.mean_min_angle_deg, 45.0) << FormatTriangleQuality(q);
  std::vector<double> areas;
  for (int64_t f = 0; f < t->mesh.num_faces(); ++f) {
    const Vector3d a = t->mesh.V.row(t->mesh.F(f, 0)), b = t->mesh.V.row(t->mesh.F(f, 1)),
                   c = t->mesh.V.row(t->mesh.F(f, 2));
    areas.push_back(0.5 * (b - a).cross(c - a).norm());
  }
  std::sort(areas.begin(), areas.end());
  // Even density on the surface: the 95th-percentile triangle is not much larger than the 5th.
  EXPECT_LT(areas[areas.size() * 95 / 100] / areas[areas.size() * 5 / 100], 3.0);
}

TEST(TessellateSphereMapTest, SameSeedSameMeshOtherSeedOtherMesh) {
  const auto map = [](const Vector3d& u) { return Vector3d(2.0 * u.x(), u.y(), 0.5 * u.z()); };
  absl::StatusOr<SphereTessellation> a = TessellateSphereMap(map, 700, 1);
  absl::StatusOr<SphereTessellation> b = TessellateSphereMap(map, 700, 1);
  absl::StatusOr<SphereTessellation> c = TessellateSphereMap(map, 700, 2);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(a->sphere_points, b->sphere_points);
  EXPECT_EQ(a->mesh.F, b->mesh.F);
  EXPECT_FALSE(a->sphere_points == c->sphere_points);
}

TEST(TessellateSphereMapTest, RejectsTooFewVertices) {
  EXPECT_EQ(TessellateSphereMap([](const Vector3d& u) { return u; }, 7, 1).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace meshae
