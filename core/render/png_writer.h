// PNG output of rendered figures through libpng: 8-bit RGB, no interlacing, default compression.
#pragma once

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/render/image.h"

namespace meshae {

// The PNG file's bytes. InvalidArgument when the image fails CheckImage; Internal when libpng reports an error.
absl::StatusOr<std::string> EncodePng(const Image& image);

// EncodePng, then WriteFileAtomically: a failure leaves no partial file at `path`.
absl::Status WritePng(const Image& image, const std::string& path);

}  // namespace meshae
