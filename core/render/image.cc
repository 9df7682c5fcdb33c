#include "core/render/image.h"

#include <algorithm>
#include <cassert>
#include <cstring>

#include "absl/strings/str_format.h"

namespace meshae {

Image::Image(int w, int h, Rgb fill) : width(w), height(h) {
  rgb.resize(3 * static_cast<size_t>(std::max(w, 0)) * static_cast<size_t>(std::max(h, 0)));
  for (size_t i = 0; i < rgb.size(); i += 3) {
    rgb[i] = fill.r;
    rgb[i + 1] = fill.g;
    rgb[i + 2] = fill.b;
  }
}

Rgb Image::at(int x, int y) const {
  assert(x >= 0 && x < width && y >= 0 && y < height);
  const size_t i = 3 * (static_cast<size_t>(y) * width + x);
  return Rgb{rgb[i], rgb[i + 1], rgb[i + 2]};
}

void Image::set(int x, int y, Rgb c) {
  assert(x >= 0 && x < width && y >= 0 && y < height);
  const size_t i = 3 * (static_cast<size_t>(y) * width + x);
  rgb[i] = c.r;
  rgb[i + 1] = c.g;
  rgb[i + 2] = c.b;
}

absl::Status CheckImage(const Image& image) {
  if (image.width <= 0 || image.height <= 0) {
    return absl::InvalidArgumentError(
        absl::StrFormat("image dimensions must be positive, got %dx%d", image.width, image.height));
  }
  const size_t expected = 3 * static_cast<size_t>(image.width) * static_cast<size_t>(image.height);
  if (image.rgb.size() != expected) {
    return absl::InvalidArgumentError(absl::StrFormat("image buffer holds %d bytes, %dx%d RGB needs %d",
                                                      image.rgb.size(), image.width, image.height, expected));
  }
  return absl::OkStatus();
}

Image HStack(const std::vector<Image>& panels, Rgb fill) {
  int width = 0, height = 0;
  for (const Image& p : panels) {
    width += p.width;
    height = std::max(height, p.height);
  }
  if (width == 0 || height == 0) return Image();
  Image out(width, height, fill);
  int x0 = 0;
  for (const Image& p : panels) {
    const int y0 = (height - p.height) / 2;
    for (int y = 0; y < p.height; ++y) {
      std::memcpy(&out.rgb[3 * (static_cast<size_t>(y0 + y) * width + x0)],
                  &p.rgb[3 * static_cast<size_t>(y) * p.width], 3 * static_cast<size_t>(p.width));
    }
    x0 += p.width;
  }
  return out;
}

}  // namespace meshae
