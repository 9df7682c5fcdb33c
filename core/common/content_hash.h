// Stable 128-bit content hashes (xxHash XXH3) for cache keys. Stable across runs and machines of the same
// endianness, so they can name files in an on-disk cache.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace meshae {

struct ContentHash {
  uint64_t high = 0;
  uint64_t low = 0;
  bool operator==(const ContentHash& o) const { return high == o.high && low == o.low; }
  bool operator!=(const ContentHash& o) const { return !(*this == o); }
  std::string Hex() const;  // 32 lowercase hex digits
};

// Incremental hasher: feed bytes in order, then Finish(). Feeding the same bytes in the same chunks or in
// different chunks gives the same hash.
class ContentHasher {
 public:
  ContentHasher();
  ~ContentHasher();
  ContentHasher(const ContentHasher&) = delete;
  ContentHasher& operator=(const ContentHasher&) = delete;

  void Update(const void* data, size_t bytes);
  void Update(std::string_view s) { Update(s.data(), s.size()); }
  template <typename T>
  void UpdateValue(const T& v) { Update(&v, sizeof(T)); }
  ContentHash Finish() const;

 private:
  void* state_;  // XXH3_state_t*, kept opaque so xxhash.h stays out of this header
};

ContentHash HashBytes(const void* data, size_t bytes);

}  // namespace meshae
