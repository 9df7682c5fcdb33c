// Little-endian binary serialisation with bounds checks, for meshae's own files (operator cache, model store).
// ByteReader never reads past its buffer and refuses declared array sizes that the remaining bytes cannot hold,
// so a truncated or hostile file yields an error instead of a huge allocation.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_format.h"

namespace meshae {

class ByteWriter {
 public:
  template <typename T>
  void Put(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    buffer_.append(reinterpret_cast<const char*>(&value), sizeof(T));
  }
  void PutBytes(const void* data, size_t bytes) { buffer_.append(static_cast<const char*>(data), bytes); }
  void PutString(std::string_view s) {
    Put<uint64_t>(s.size());
    PutBytes(s.data(), s.size());
  }
  // Element count, then the raw elements.
  template <typename T>
  void PutArray(const T* data, uint64_t count) {
    Put<uint64_t>(count);
    PutBytes(data, count * sizeof(T));
  }
  const std::string& bytes() const { return buffer_; }
  std::string Release() { return std::move(buffer_); }

 private:
  std::string buffer_;
};

class ByteReader {
 public:
  explicit ByteReader(std::string_view bytes) : bytes_(bytes) {}

  template <typename T>
  absl::Status Get(T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    if (remaining() < sizeof(T)) return Truncated(sizeof(T));
    std::memcpy(&value, bytes_.data() + offset_, sizeof(T));
    offset_ += sizeof(T);
    return absl::OkStatus();
  }
  absl::Status GetString(std::string& s, uint64_t max_size = uint64_t{1} << 30) {
    uint64_t size = 0;
    if (auto st = Get(size); !st.ok()) return st;
    if (size > max_size || size > remaining()) return Oversized(size, 1);
    s.assign(bytes_.data() + offset_, size);
    offset_ += size;
    return absl::OkStatus();
  }
  // Reads an array written by PutArray; `expected` (if not ~0) must match the stored count.
  template <typename T>
  absl::Status GetArray(T* out, uint64_t expected) {
    uint64_t count = 0;
    if (auto st = Get(count); !st.ok()) return st;
    if (count != expected) {
      return absl::DataLossError(absl::StrFormat("array at byte %d has %d elements, expected %d", offset_, count, expected));
    }
    if (count > remaining() / sizeof(T)) return Oversized(count, sizeof(T));
    std::memcpy(out, bytes_.data() + offset_, count * sizeof(T));
    offset_ += count * sizeof(T);
    return absl::OkStatus();
  }
  template <typename T>
  absl::Status GetVector(std::vector<T>& out, uint64_t max_count) {
    uint64_t count = 0;
    if (auto st = Get(count); !st.ok()) return st;
    if (count > max_count || count > remaining() / sizeof(T)) return Oversized(count, sizeof(T));
    out.resize(count);
    std::memcpy(out.data(), bytes_.data() + offset_, count * sizeof(T));
    offset_ += count * sizeof(T);
    return absl::OkStatus();
  }
  size_t remaining() const { return bytes_.size() - offset_; }
  size_t offset() const { return offset_; }

 private:
  absl::Status Truncated(size_t wanted) const {
    return absl::DataLossError(
        absl::StrFormat("truncated data: %d bytes wanted at offset %d, %d left", wanted, offset_, remaining()));
  }
  absl::Status Oversized(uint64_t count, size_t element) const {
    return absl::DataLossError(absl::StrFormat("declared size %d x %d bytes at offset %d exceeds the %d bytes left",
                                               count, element, offset_, remaining()));
  }
  std::string_view bytes_;
  size_t offset_ = 0;
};

}  // namespace meshae
