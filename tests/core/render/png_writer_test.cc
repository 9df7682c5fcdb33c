#include "core/render/png_writer.h"

#include <png.h>

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/common/file_util.h"
#include "core/mesh/primitives.h"
#include "core/render/rasterizer.h"

namespace meshae {
namespace {

// Decodes with libpng's simplified API, independently of the writer's code path.
bool DecodeWithLibpng(const std::string& bytes, Image& out) {
  png_image image;
  std::memset(&image, 0, sizeof(image));
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&image, bytes.data(), bytes.size())) return false;
  image.format = PNG_FORMAT_RGB;
  out.width = static_cast<int>(image.width);
  out.height = static_cast<int>(image.height);
  out.rgb.resize(PNG_IMAGE_SIZE(image));
  if (!png_image_finish_read(&image, nullptr, out.rgb.data(), 0, nullptr)) return false;
  return true;
}

Image TestPattern() {
  Image image(37, 23, Rgb{});
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      image.set(x, y, Rgb{static_cast<uint8_t>(7 * x), static_cast<uint8_t>(11 * y), static_cast<uint8_t>(x ^ y)});
    }
  }
  return image;
}

TEST(PngWriterTest, EncodesWithTheSignatureAndRoundTripsThroughLibpng) {
  const Image image = TestPattern();
  absl::StatusOr<std::string> bytes = EncodePng(image);
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  ASSERT_GE(bytes->size(), 8u);
  EXPECT_EQ(bytes->substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  Image decoded;
  ASSERT_TRUE(DecodeWithLibpng(*bytes, decoded));
  EXPECT_EQ(decoded.width, image.width);
  EXPECT_EQ(decoded.height, image.height);
  EXPECT_EQ(decoded.rgb, image.rgb);
}

TEST(PngWriterTest, WritesARenderedMeshToAFile) {
  RenderOptions options;
  options.width = 48;
  options.height = 60;
  absl::StatusOr<Image> image = RenderMesh(MakeIcosphere(2), {}, options);
  ASSERT_TRUE(image.ok());
  const std::string path = ::testing::TempDir() + "/render_test_sphere.png";
  ASSERT_TRUE(WritePng(*image, path).ok());
  absl::StatusOr<std::string> bytes = ReadFileToString(path);
  ASSERT_TRUE(bytes.ok());
  Image decoded;
  ASSERT_TRUE(DecodeWithLibpng(*bytes, decoded));
  EXPECT_EQ(decoded.width, 48);
  EXPECT_EQ(decoded.height, 60);
  EXPECT_EQ(decoded.rgb, image->rgb);
  std::remove(path.c_str());
}

TEST(PngWriterTest, RefusesInconsistentImages) {
  Image image = TestPattern();
  image.rgb.resize(10);
  EXPECT_EQ(EncodePng(image).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(WritePng(Image(), ::testing::TempDir() + "/never.png").code(), absl::StatusCode::kInvalidArgument);
}

TEST(PngWriterTest, ReportsAnUnwritablePath) {
  EXPECT_FALSE(WritePng(TestPattern(), "/nonexistent-dir-for-render-test/x.png").ok());
}

}  // namespace
}  // namespace meshae
