// What every fuzz target shares (fuzz/README.md). A target treats every non-OK absl::Status of a reader as the right
// answer to a hostile input; it fails only on what is a bug whatever the input: a sanitizer report, an exception or
// abort, or a broken promise of the API it calls, which FuzzCheck turns into an abort so that libFuzzer keeps the
// input.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "spdlog/spdlog.h"

namespace meshae::fuzz {

inline std::string_view AsBytes(const uint8_t* data, size_t size) {
  return std::string_view(reinterpret_cast<const char*>(data), size);
}

// Readers log warnings about what they accept (e.g. fan-triangulated polygons); at thousands of inputs a second
// that is all the output would be, and the writing alone would halve the speed.
inline void QuietLogs() { spdlog::set_level(spdlog::level::off); }

[[noreturn]] inline void FuzzFail(const std::string& what) {
  std::fprintf(stderr, "fuzz check failed: %s\n", what.c_str());
  std::abort();
}

inline void FuzzCheck(bool ok, const std::string& what) {
  if (!ok) FuzzFail(what);
}

}  // namespace meshae::fuzz
