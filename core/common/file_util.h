// Whole-file reads with a size cap, and atomic writes (temporary file in the same directory, fsync, rename), so
// that readers never observe a half-written file.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace meshae {

// NotFound when the file does not exist, ResourceExhausted when it is larger than max_bytes.
absl::StatusOr<std::string> ReadFileToString(const std::string& path, int64_t max_bytes = int64_t{1} << 31);

absl::Status WriteFileAtomically(const std::string& path, std::string_view contents);

}  // namespace meshae
