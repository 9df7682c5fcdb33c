#include "core/render/image.h"

#include <gtest/gtest.h>

namespace meshae {
namespace {

TEST(ImageTest, FillAndAccess) {
  Image image(3, 2, Rgb{1, 2, 3});
  EXPECT_EQ(image.rgb.size(), 18u);
  EXPECT_EQ(image.at(2, 1), (Rgb{1, 2, 3}));
  image.set(1, 0, Rgb{9, 8, 7});
  EXPECT_EQ(image.at(1, 0), (Rgb{9, 8, 7}));
  EXPECT_TRUE(CheckImage(image).ok());
}

TEST(ImageTest, CheckImageRefusesInconsistentBuffers) {
  Image image(4, 4, Rgb{});
  image.rgb.pop_back();
  EXPECT_EQ(CheckImage(image).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(CheckImage(Image()).code(), absl::StatusCode::kInvalidArgument);
}

TEST(ImageTest, HStackWidthIsTheSumAndPanelsKeepTheirPixels) {
  const Image a(5, 4, Rgb{255, 0, 0}), b(7, 8, Rgb{0, 255, 0}), c(1, 2, Rgb{0, 0, 255});
  const Image out = HStack({a, b, c}, Rgb{10, 10, 10});
  EXPECT_EQ(out.width, 5 + 7 + 1);
  EXPECT_EQ(out.height, 8);
  ASSERT_TRUE(CheckImage(out).ok());
  EXPECT_EQ(out.at(0, 2), (Rgb{255, 0, 0}));    // a is centred: rows 2..5
  EXPECT_EQ(out.at(0, 0), (Rgb{10, 10, 10}));   // above a: fill
  EXPECT_EQ(out.at(5, 0), (Rgb{0, 255, 0}));
  EXPECT_EQ(out.at(11, 7), (Rgb{0, 255, 0}));
  EXPECT_EQ(out.at(12, 3), (Rgb{0, 0, 255}));
  EXPECT_EQ(out.at(12, 0), (Rgb{10, 10, 10}));
  EXPECT_EQ(HStack({}).width, 0);
}

}  // namespace
}  // namespace meshae
