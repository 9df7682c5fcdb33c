#include "core/render/rasterizer.h"

#include <limits>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/mesh/primitives.h"

namespace meshae {
namespace {

using ::testing::HasSubstr;

RenderOptions SmallOptions() {
  RenderOptions options;
  options.width = 64;
  options.height = 80;
  options.supersampling = 1;
  return options;
}

int CountNonBackground(const Image& image, Rgb background) {
  int count = 0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) count += image.at(x, y) != background;
  }
  return count;
}

bool IsReddish(Rgb c) { return c.r > 120 && c.g < 40 && c.b < 40; }
bool IsBluish(Rgb c) { return c.b > 120 && c.r < 40 && c.g < 40; }

// Red where `select(vertex)` holds, blue elsewhere.
template <typename Select>
std::vector<Rgb> TwoColors(const TriMesh& mesh, Select select) {
  std::vector<Rgb> colors(mesh.num_vertices());
  for (int64_t v = 0; v < mesh.num_vertices(); ++v) {
    colors[v] = select(mesh.V.row(v)) ? Rgb{255, 0, 0} : Rgb{0, 0, 255};
  }
  return colors;
}

TEST(RasterizerTest, SphereCoversTheCentreAndLeavesTheCorners) {
  const RenderOptions options = SmallOptions();
  absl::StatusOr<Image> image = RenderMesh(MakeIcosphere(3), {}, options);
  ASSERT_TRUE(image.ok()) << image.status();
  ASSERT_EQ(image->width, 64);
  ASSERT_EQ(image->height, 80);
  EXPECT_NE(image->at(32, 40), options.background);
  for (auto [x, y] : {std::pair{0, 0}, {63, 0}, {0, 79}, {63, 79}}) EXPECT_EQ(image->at(x, y), options.background);
  // Lit from the front: the centre is brighter than the ambient-only grey.
  EXPECT_GT(image->at(32, 40).r, options.default_color.r * options.ambient + 20);
}

TEST(RasterizerTest, SupersamplingKeepsTheRequestedSize) {
  RenderOptions options = SmallOptions();
  options.supersampling = 3;
  absl::StatusOr<Image> image = RenderMesh(MakeIcosphere(2), {}, options);
  ASSERT_TRUE(image.ok()) << image.status();
  EXPECT_EQ(image->width, 64);
  EXPECT_EQ(image->height, 80);
  EXPECT_NE(image->at(32, 40), options.background);
  EXPECT_EQ(image->at(0, 0), options.background);
}

TEST(RasterizerTest, FrontViewHasYUpAndXRight) {
  const TriMesh sphere = MakeIcosphere(3);
  const RenderOptions options = SmallOptions();
  absl::StatusOr<Image> up = RenderMesh(sphere, TwoColors(sphere, [](auto p) { return p.y() > 0; }), options);
  ASSERT_TRUE(up.ok()) << up.status();
  EXPECT_TRUE(IsReddish(up->at(32, 25))) << int(up->at(32, 25).r);  // upper half of the image
  EXPECT_TRUE(IsBluish(up->at(32, 55)));
  absl::StatusOr<Image> right = RenderMesh(sphere, TwoColors(sphere, [](auto p) { return p.x() > 0; }), options);
  ASSERT_TRUE(right.ok());
  EXPECT_TRUE(IsReddish(right->at(45, 40)));
  EXPECT_TRUE(IsBluish(right->at(19, 40)));
}

TEST(RasterizerTest, SideViewLooksAlongMinusX) {
  const TriMesh sphere = MakeIcosphere(3);
  RenderOptions options = SmallOptions();
  options.yaw_degrees = *YawForView("side");
  absl::StatusOr<Image> image = RenderMesh(sphere, TwoColors(sphere, [](auto p) { return p.x() > 0; }), options);
  ASSERT_TRUE(image.ok());
  EXPECT_TRUE(IsReddish(image->at(32, 40)));  // the +x hemisphere faces the viewer
  // -z to the right.
  absl::StatusOr<Image> z = RenderMesh(sphere, TwoColors(sphere, [](auto p) { return p.z() < 0; }), options);
  ASSERT_TRUE(z.ok());
  EXPECT_TRUE(IsReddish(z->at(45, 40)));
  EXPECT_TRUE(IsBluish(z->at(19, 40)));
}

TEST(RasterizerTest, FrontAndSideDifferOnAnElongatedShape) {
  TriMesh ellipsoid = MakeIcosphere(3);
  ellipsoid.V.col(0) *= 3.0;  // long in x: a flat ellipse from the front, a disk from the side
  RenderOptions options = SmallOptions();
  absl::StatusOr<Image> front = RenderMesh(ellipsoid, {}, options);
  options.yaw_degrees = 90.0;
  absl::StatusOr<Image> side = RenderMesh(ellipsoid, {}, options);
  ASSERT_TRUE(front.ok() && side.ok());
  EXPECT_NE(front->rgb, side->rgb);
  EXPECT_GT(CountNonBackground(*side, options.background), 2 * CountNonBackground(*front, options.background));
  EXPECT_EQ(front->at(32, 25), options.background);
  EXPECT_NE(side->at(32, 25), options.background);
}

TEST(RasterizerTest, SharedFrameBoxGivesTheSameScale) {
  const TriMesh small = MakeIcosphere(2, 1.0), large = MakeIcosphere(2, 2.0);
  RenderOptions options = SmallOptions();
  options.frame_box = BoundsOf({&small.V, &large.V});
  absl::StatusOr<Image> a = RenderMesh(small, {}, options), b = RenderMesh(large, {}, options);
  ASSERT_TRUE(a.ok() && b.ok());
  const int na = CountNonBackground(*a, options.background), nb = CountNonBackground(*b, options.background);
  EXPECT_NEAR(static_cast<double>(nb) / na, 4.0, 0.6);  // area ratio of the silhouettes
  // Without the shared box each fills the image alike.
  options.frame_box.reset();
  a = RenderMesh(small, {}, options);
  b = RenderMesh(large, {}, options);
  EXPECT_EQ(CountNonBackground(*a, options.background), CountNonBackground(*b, options.background));
}

TEST(RasterizerTest, ZBufferHidesTheQuadBehind) {
  TriMesh big = MakeGrid(4, 4, 4.0, 4.0);         // z = 0
  TriMesh small = MakeGrid(1, 1, 1.0, 1.0);
  small.V.rowwise() += Eigen::RowVector3d(1.5, 1.5, 1.0);  // in front (the front view looks along -z)
  const RenderOptions options = SmallOptions();
  for (bool small_first : {false, true}) {
    const TriMesh both = small_first ? ConcatenateMeshes(small, big) : ConcatenateMeshes(big, small);
    const int64_t small_begin = small_first ? 0 : big.num_vertices();
    std::vector<Rgb> colors(both.num_vertices(), Rgb{0, 0, 255});
    for (int64_t v = small_begin; v < small_begin + small.num_vertices(); ++v) colors[v] = Rgb{255, 0, 0};
    absl::StatusOr<Image> image = RenderMesh(both, colors, options);
    ASSERT_TRUE(image.ok()) << image.status();
    EXPECT_TRUE(IsReddish(image->at(32, 40))) << "small first: " << small_first;
    EXPECT_TRUE(IsBluish(image->at(10, 40)));
  }
  // Behind the big one, the small quad is hidden.
  small.V.col(2).setConstant(-1.0);
  const TriMesh both = ConcatenateMeshes(small, big);
  std::vector<Rgb> colors(both.num_vertices(), Rgb{0, 0, 255});
  for (int64_t v = 0; v < small.num_vertices(); ++v) colors[v] = Rgb{255, 0, 0};
  absl::StatusOr<Image> image = RenderMesh(both, colors, options);
  ASSERT_TRUE(image.ok());
  EXPECT_TRUE(IsBluish(image->at(32, 40)));
}

TEST(RasterizerTest, TwoSidedLightingLightsBackFaces) {
  TriMesh grid = MakeGrid(2, 2);
  TriMesh flipped = grid;
  flipped.F.col(1).swap(flipped.F.col(2));  // same quad, normals towards -z
  RenderOptions options = SmallOptions();
  options.shading = Shading::kFlat;
  absl::StatusOr<Image> a = RenderMesh(grid, {}, options), b = RenderMesh(flipped, {}, options);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->at(32, 40), b->at(32, 40));
  EXPECT_GT(a->at(32, 40).r, 150);
}

TEST(RasterizerTest, RefusesHostileInput) {
  const RenderOptions options = SmallOptions();
  const auto expect_invalid = [&](const TriMesh& mesh, const std::vector<Rgb>& colors, const RenderOptions& o,
                                  const std::string& needle) {
    absl::StatusOr<Image> image = RenderMesh(mesh, colors, o);
    ASSERT_FALSE(image.ok()) << needle;
    EXPECT_EQ(image.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(image.status().message()), HasSubstr(needle));
  };
  expect_invalid(TriMesh{}, {}, options, "empty");
  TriMesh nan = MakeIcosphere(1);
  nan.V(7, 1) = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(nan, {}, options, "vertex 7");
  TriMesh inf = MakeIcosphere(1);
  inf.V(3, 0) = std::numeric_limits<double>::infinity();
  expect_invalid(inf, {}, options, "vertex 3");
  TriMesh out_of_range = MakeIcosphere(1);
  out_of_range.F(5, 2) = static_cast<int>(out_of_range.num_vertices());
  expect_invalid(out_of_range, {}, options, "face 5");
  out_of_range.F(5, 2) = -1;
  expect_invalid(out_of_range, {}, options, "face 5");
  TriMesh degenerate;
  degenerate.V.resize(3, 3);
  degenerate.V << 0, 0, 0, 1, 1, 1, 2, 2, 2;  // collinear
  degenerate.F.resize(1, 3);
  degenerate.F << 0, 1, 2;
  expect_invalid(degenerate, {}, options, "positive finite area");
  TriMesh huge = MakeIcosphere(1, 1e300);
  expect_invalid(huge, {}, options, "overflow");

  const TriMesh sphere = MakeIcosphere(1);
  expect_invalid(sphere, std::vector<Rgb>(3), options, "vertex colours");
  RenderOptions o = options;
  o.width = 100000;
  expect_invalid(sphere, {}, o, "image size");
  o = options;
  o.height = 0;
  expect_invalid(sphere, {}, o, "image size");
  o = options;
  o.pitch_degrees = 90.0;
  expect_invalid(sphere, {}, o, "pitch");
  o = options;
  o.yaw_degrees = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(sphere, {}, o, "finite");
  o = options;
  o.light_direction.setZero();
  expect_invalid(sphere, {}, o, "light");
  o = options;
  o.supersampling = 9;
  expect_invalid(sphere, {}, o, "supersampling");
  o = options;
  BoundingBox point;
  point.min = point.max = Eigen::RowVector3d(1, 2, 3);
  o.frame_box = point;
  expect_invalid(sphere, {}, o, "single point");
  EXPECT_EQ(YawForView("top").status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace meshae
