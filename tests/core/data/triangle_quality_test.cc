#include "core/data/triangle_quality.h"

#include <cmath>

#include <gtest/gtest.h>

namespace meshae {
namespace {

TEST(TriangleQualityTest, AnglesOfKnownTriangles) {
  TriMesh mesh;
  mesh.V.resize(5, 3);
  mesh.V << 0, 0, 0,  //
      1, 0, 0,        //
      0.5, std::sqrt(3.0) / 2, 0,
      0, 0, 1,  //
      1, 0, 1;
  mesh.F.resize(2, 3);
  mesh.F << 0, 1, 2,  // equilateral: 60, 60, 60
      0, 4, 3;        // right isosceles (legs 1 and 1): 45, 45, 90
  const TriangleQuality q = MeasureTriangleQuality(mesh);
  EXPECT_NEAR(q.min_angle_deg, 45.0, 1e-9);
  EXPECT_NEAR(q.max_angle_deg, 90.0, 1e-9);
  EXPECT_NEAR(q.mean_min_angle_deg, 52.5, 1e-9);
  EXPECT_EQ(q.fraction_below_20deg, 0.0);
  EXPECT_FALSE(FormatTriangleQuality(q).empty());
}

TEST(TriangleQualityTest, ASliverIsCounted) {
  TriMesh mesh;
  mesh.V.resize(3, 3);
  mesh.V << 0, 0, 0, 1, 0, 0, 0.5, 0.01, 0;
  mesh.F.resize(1, 3);
  mesh.F << 0, 1, 2;
  const TriangleQuality q = MeasureTriangleQuality(mesh);
  EXPECT_LT(q.min_angle_deg, 2.0);
  EXPECT_EQ(q.fraction_below_10deg, 1.0);
}

}  // namespace
}  // namespace meshae
