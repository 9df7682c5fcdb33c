#include "core/render/color_map.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "absl/strings/str_format.h"
#include "core/render/digit_font.h"

namespace meshae {
namespace {

// viridis at t = k / 8, k = 0..8 (published palette values).
constexpr Rgb kViridisAnchors[] = {
    {0x44, 0x01, 0x54}, {0x47, 0x2D, 0x7B}, {0x3B, 0x52, 0x8B}, {0x2C, 0x72, 0x8E}, {0x21, 0x90, 0x8C},
    {0x27, 0xAD, 0x81}, {0x5D, 0xC8, 0x63}, {0xAA, 0xDC, 0x32}, {0xFD, 0xE7, 0x25},
};
constexpr int kNumAnchors = sizeof(kViridisAnchors) / sizeof(kViridisAnchors[0]);
constexpr int kMaxStripSide = 8192;

uint8_t Mix(uint8_t a, uint8_t b, double f) {
  return static_cast<uint8_t>(std::lround(a + (static_cast<double>(b) - a) * f));
}

}  // namespace

Rgb Viridis(double t) {
  if (!(t > 0.0)) t = 0.0;  // also NaN
  if (t > 1.0) t = 1.0;
  const double s = t * (kNumAnchors - 1);
  const int k = std::min(static_cast<int>(s), kNumAnchors - 2);
  const double f = s - k;
  const Rgb& a = kViridisAnchors[k];
  const Rgb& b = kViridisAnchors[k + 1];
  return Rgb{Mix(a.r, b.r, f), Mix(a.g, b.g, f), Mix(a.b, b.b, f)};
}

double Luma(Rgb c) { return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b; }

absl::StatusOr<Image> ColorBar(const ColorBarOptions& options) {
  if (options.width <= 0 || options.height <= 0 || options.width > kMaxStripSide ||
      options.height > kMaxStripSide) {
    return absl::InvalidArgumentError(absl::StrFormat("colour bar size %dx%d is outside 1..%d", options.width,
                                                      options.height, kMaxStripSide));
  }
  if (options.bar_width <= 0 || options.margin < 0 || options.bar_width + 2 > options.width ||
      2 * options.margin >= options.height) {
    return absl::InvalidArgumentError(absl::StrFormat("colour bar of width %d and margin %d does not fit %dx%d",
                                                      options.bar_width, options.margin, options.width,
                                                      options.height));
  }
  if (options.label_scale < 1 || options.label_scale > 16) {
    return absl::InvalidArgumentError(absl::StrFormat("label scale %d is outside 1..16", options.label_scale));
  }
  Image out(options.width, options.height, options.background);
  const int x0 = 2;  // a thin gap from the panel on the left
  const int top = options.margin, bottom = options.height - options.margin;  // bar rows [top, bottom)
  const int rows = bottom - top;
  for (int y = top; y < bottom; ++y) {
    const double t = rows > 1 ? 1.0 - static_cast<double>(y - top) / (rows - 1) : 1.0;
    const Rgb c = Viridis(t);
    for (int x = x0; x < x0 + options.bar_width; ++x) out.set(x, y, c);
  }
  if (options.labels) {
    const int text_x = x0 + options.bar_width + 4;
    const int glyph_h = kDigitFontHeight * options.label_scale;
    const std::string max_label = absl::StrFormat("%.3g", options.max_value);
    const std::string min_label = absl::StrFormat("%.3g", options.min_value);
    DrawText(out, max_label, text_x, std::max(0, top - glyph_h / 2), options.label_scale, options.text);
    DrawText(out, min_label, text_x, std::min(options.height - glyph_h, bottom - 1 - glyph_h / 2),
             options.label_scale, options.text);
  }
  return out;
}

}  // namespace meshae
