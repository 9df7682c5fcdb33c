#include "core/data/shape_families.h"

#include <cmath>
#include <set>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/data/deterministic_random.h"

namespace meshae {
namespace {

using Eigen::Vector3d;

Vector3d RandomUnitVector(DeterministicRandom& random) {
  // Uniform on the sphere: z uniform in [-1, 1], azimuth uniform (Archimedes).
  const double z = random.Uniform(-1, 1), phi = random.Uniform(0, 2 * M_PI), r = std::sqrt(1 - z * z);
  return Vector3d(r * std::cos(phi), r * std::sin(phi), z);
}

TEST(ShapeFamiliesTest, CategoryNamesRoundTrip) {
  for (ShapeCategory category : AllShapeCategories()) {
    absl::StatusOr<ShapeCategory> parsed = ShapeCategoryFromName(ShapeCategoryName(category));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, category);
  }
  EXPECT_EQ(ShapeCategoryFromName("horse").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(AllShapeCategories().size(), static_cast<size_t>(kNumShapeCategories));
}

TEST(ShapeFamiliesTest, ParameterNamesAreUniqueAndTheRestPoseIsZero) {
  for (ShapeCategory category : AllShapeCategories()) {
    const std::vector<std::string>& names = PoseParameterNames(category);
    EXPECT_GE(names.size(), 8u) << ShapeCategoryName(category);
    EXPECT_EQ(std::set<std::string>(names.begin(), names.end()).size(), names.size());
    const ShapePose rest = RestPose(category);
    EXPECT_EQ(rest.category, category);
    EXPECT_EQ(rest.parameters, std::vector<double>(names.size(), 0.0));
  }
  EXPECT_THAT(PoseParameterNames(ShapeCategory::kWorm), ::testing::Contains("body.twist"));
  EXPECT_THAT(PoseParameterNames(ShapeCategory::kQuadruped), ::testing::Contains("leg_hind_left.knee.side"));
}

TEST(ShapeFamiliesTest, RandomPosesAreDeterministicVariedAndNeverFold) {
  for (ShapeCategory category : AllShapeCategories()) {
    EXPECT_LT(MaxBendingRatio(RestPose(category)), 0.8) << ShapeCategoryName(category);
    EXPECT_EQ(RandomPose(category, 4).parameters, RandomPose(category, 4).parameters);
    EXPECT_NE(RandomPose(category, 4).parameters, RandomPose(category, 5).parameters);
    double largest_ratio = 0.0;
    for (uint64_t seed = 0; seed < 200; ++seed) {
      const ShapePose pose = RandomPose(category, seed);
      ASSERT_EQ(pose.parameters.size(), PoseParameterNames(category).size());
      largest_ratio = std::max(largest_ratio, MaxBendingRatio(pose));
    }
    EXPECT_LE(largest_ratio, 0.8 + 1e-6) << ShapeCategoryName(category);
    EXPECT_GT(largest_ratio, 0.3) << ShapeCategoryName(category) << ": poses barely bend";
  }
}

TEST(ShapeFamiliesTest, MapIsContinuousAndTheRestPoseIsStarShaped) {
  DeterministicRandom random(17);
  for (ShapeCategory category : AllShapeCategories()) {
    absl::StatusOr<PosedShapeMap> rest = PosedShapeMap::Create(RestPose(category));
    absl::StatusOr<PosedShapeMap> posed = PosedShapeMap::Create(RandomPose(category, 3));
    ASSERT_TRUE(rest.ok() && posed.ok());
    double largest_stretch = 0.0;
    for (int i = 0; i < 20000; ++i) {
      const Vector3d u = RandomUnitVector(random);
      const Vector3d nearby = (u + 1e-6 * RandomUnitVector(random)).normalized();
      const double step = (nearby - u).norm();
      largest_stretch = std::max(largest_stretch, (posed->Map(nearby) - posed->Map(u)).norm() / step);
      // The rest surface is star-shaped about the origin: every ray leaves it once, outwards.
      EXPECT_GT(rest->Map(u).dot(u), 0.0);
    }
    // A jump in the map would show up as an enormous difference quotient.
    EXPECT_LT(largest_stretch, 200.0) << ShapeCategoryName(category);
  }
}

TEST(ShapeFamiliesTest, MalformedPosesAreRejected) {
  ShapePose pose = RestPose(ShapeCategory::kQuadruped);
  pose.parameters.push_back(0.0);
  EXPECT_EQ(PosedShapeMap::Create(pose).status().code(), absl::StatusCode::kInvalidArgument);
  pose = RestPose(ShapeCategory::kQuadruped);
  pose.parameters[3] = INFINITY;
  EXPECT_EQ(PosedShapeMap::Create(pose).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ShapeFamiliesTest, InterpolatedPosesAreValid) {
  const ShapePose a = RandomPose(ShapeCategory::kStar, 1), b = RandomPose(ShapeCategory::kStar, 2);
  ShapePose mid = a;
  for (size_t i = 0; i < mid.parameters.size(); ++i) mid.parameters[i] = 0.5 * (a.parameters[i] + b.parameters[i]);
  EXPECT_TRUE(PosedShapeMap::Create(mid).ok());
}

}  // namespace
}  // namespace meshae
