#include "core/render/color_map.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace meshae {
namespace {

TEST(ColorMapTest, ExtremesDifferAndMatchViridisEnds) {
  const Rgb lo = Viridis(0.0), hi = Viridis(1.0);
  EXPECT_NE(lo, hi);
  EXPECT_EQ(lo, (Rgb{0x44, 0x01, 0x54}));  // dark purple
  EXPECT_EQ(hi, (Rgb{0xFD, 0xE7, 0x25}));  // yellow
  EXPECT_GT(Luma(hi) - Luma(lo), 150.0);
}

TEST(ColorMapTest, LumaIsMonotone) {
  double previous = -1.0;
  for (int i = 0; i <= 1000; ++i) {
    const double luma = Luma(Viridis(i / 1000.0));
    EXPECT_GE(luma, previous - 0.75) << "t = " << i / 1000.0;  // one rounding step of slack between neighbours
    previous = luma;
  }
  for (int i = 0; i < 20; ++i) EXPECT_LT(Luma(Viridis(i / 20.0)), Luma(Viridis((i + 1) / 20.0)));
}

TEST(ColorMapTest, ClampsAndMapsNanToZero) {
  EXPECT_EQ(Viridis(-3.0), Viridis(0.0));
  EXPECT_EQ(Viridis(7.0), Viridis(1.0));
  EXPECT_EQ(Viridis(std::numeric_limits<double>::quiet_NaN()), Viridis(0.0));
  EXPECT_EQ(Viridis(std::numeric_limits<double>::infinity()), Viridis(1.0));
}

TEST(ColorMapTest, ColorBarRunsFromMinAtTheBottomToMaxAtTheTop) {
  ColorBarOptions options;
  options.width = 80;
  options.height = 200;
  options.bar_width = 20;
  options.margin = 10;
  options.min_value = 0.0;
  options.max_value = 0.0125;
  absl::StatusOr<Image> bar = ColorBar(options);
  ASSERT_TRUE(bar.ok()) << bar.status();
  EXPECT_EQ(bar->width, 80);
  EXPECT_EQ(bar->height, 200);
  EXPECT_EQ(bar->at(10, 10), Viridis(1.0));
  EXPECT_EQ(bar->at(10, 189), Viridis(0.0));
  EXPECT_EQ(bar->at(10, 5), options.background);
  // Labels: some text-coloured pixels right of the bar.
  int text_pixels = 0;
  for (int y = 0; y < bar->height; ++y) {
    for (int x = 24; x < bar->width; ++x) text_pixels += bar->at(x, y) == options.text;
  }
  EXPECT_GT(text_pixels, 20);
  options.labels = false;
  bar = ColorBar(options);
  ASSERT_TRUE(bar.ok());
  text_pixels = 0;
  for (int y = 0; y < bar->height; ++y) {
    for (int x = 24; x < bar->width; ++x) text_pixels += bar->at(x, y) == options.text;
  }
  EXPECT_EQ(text_pixels, 0);
}

TEST(ColorMapTest, ColorBarRefusesBadSizes) {
  ColorBarOptions options;
  options.height = 0;
  EXPECT_EQ(ColorBar(options).status().code(), absl::StatusCode::kInvalidArgument);
  options = {};
  options.width = 100000;
  EXPECT_EQ(ColorBar(options).status().code(), absl::StatusCode::kInvalidArgument);
  options = {};
  options.bar_width = options.width;
  EXPECT_EQ(ColorBar(options).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace meshae
