#include "core/render/png_writer.h"

#include <png.h>

#include <csetjmp>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/common/file_util.h"

namespace meshae {
namespace {

// libpng reports errors through a callback that must not return; it longjmps back to EncodePng's setjmp. The
// message is kept for the status.
struct WriteContext {
  std::string bytes;
  std::string error;
};

void AppendBytes(png_structp png, png_bytep data, png_size_t length) {
  auto* context = static_cast<WriteContext*>(png_get_io_ptr(png));
  context->bytes.append(reinterpret_cast<const char*>(data), length);
}

void Flush(png_structp) {}

void OnError(png_structp png, png_const_charp message) {
  auto* context = static_cast<WriteContext*>(png_get_error_ptr(png));
  context->error = message;
  png_longjmp(png, 1);
}

void OnWarning(png_structp, png_const_charp) {}

}  // namespace

absl::StatusOr<std::string> EncodePng(const Image& image) {
  if (absl::Status s = CheckImage(image); !s.ok()) return s;
  WriteContext context;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &context, OnError, OnWarning);
  if (png == nullptr) return absl::InternalError("libpng: png_create_write_struct failed");
  png_infop info = png_create_info_struct(png);
  if (info == nullptr) {
    png_destroy_write_struct(&png, nullptr);
    return absl::InternalError("libpng: png_create_info_struct failed");
  }
  // Row pointers built before setjmp, so nothing with a destructor is created between setjmp and longjmp.
  std::vector<png_bytep> rows(image.height);
  for (int y = 0; y < image.height; ++y) {
    rows[y] = const_cast<png_bytep>(image.rgb.data() + 3 * static_cast<size_t>(y) * image.width);
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return absl::InternalError(absl::StrCat("libpng: ", context.error));
  }
  png_set_write_fn(png, &context, AppendBytes, Flush);
  png_set_IHDR(png, info, image.width, image.height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return std::move(context.bytes);
}

absl::Status WritePng(const Image& image, const std::string& path) {
  absl::StatusOr<std::string> bytes = EncodePng(image);
  if (!bytes.ok()) return bytes.status();
  return WriteFileAtomically(path, *bytes);
}

}  // namespace meshae
