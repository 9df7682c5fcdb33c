// The 8-bit RGB raster the renderer produces and the PNG writer consumes, and the few whole-image operations a
// figure needs (panels side by side).
#pragma once

#include <cstdint>
#include <vector>

#include "absl/status/status.h"

namespace meshae {

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;

  friend bool operator==(const Rgb& a, const Rgb& b) { return a.r == b.r && a.g == b.g && a.b == b.b; }
  friend bool operator!=(const Rgb& a, const Rgb& b) { return !(a == b); }
};

// Row-major, top row first, 3 bytes per pixel (r, g, b): rgb.size() == 3 * width * height.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;

  Image() = default;
  Image(int w, int h, Rgb fill);

  Rgb at(int x, int y) const;  // no bounds check beyond an assert
  void set(int x, int y, Rgb c);
};

// InvalidArgument when the dimensions are not positive or the buffer size does not match them.
absl::Status CheckImage(const Image& image);

// Panels left to right; the result is as wide as their widths together and as tall as the tallest one, shorter
// panels centred vertically on `fill`. An empty list gives an empty image. Every panel must pass CheckImage.
Image HStack(const std::vector<Image>& panels, Rgb fill = Rgb{255, 255, 255});

}  // namespace meshae
