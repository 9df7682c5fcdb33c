#include "core/mesh/format_common.h"

#include <charconv>
#include <cstring>

#include "absl/strings/escaping.h"
#include "absl/strings/str_format.h"

namespace meshae {
namespace mesh_io_internal {

std::string Quote(absl::string_view s) {
  constexpr size_t kMaxShown = 32;  // hostile tokens can be megabytes long
  if (s.size() <= kMaxShown) return absl::StrCat("'", absl::CHexEscape(s), "'");
  return absl::StrCat("'", absl::CHexEscape(s.substr(0, kMaxShown)), "...'");
}

// For a token reader's result, which is empty at the end of the text.
std::string QuoteOrEnd(absl::string_view token) { return token.empty() ? "the end of the file" : Quote(token); }

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f'; }

absl::string_view StripBom(absl::string_view text) {
  return text.substr(0, 3) == "\xEF\xBB\xBF" ? text.substr(3) : text;
}

// A NUL byte never occurs in the text formats; finding one turns "binary garbage" into a clear error instead of
// a parse error somewhere in the middle.
absl::Status CheckText(absl::string_view text) {
  const size_t nul = text.find('\0');
  if (nul == absl::string_view::npos) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrFormat("binary data in a text file (NUL byte at offset %d)", nul));
}

namespace {

// std::from_chars is locale-independent and reports overflow, but does not accept a leading '+'.
absl::string_view StripPlus(absl::string_view s) {
  return s.size() > 1 && s[0] == '+' && s[1] != '+' && s[1] != '-' ? s.substr(1) : s;
}

}  // namespace

bool ParseDouble(absl::string_view s, double* value) {
  s = StripPlus(s);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), *value);
  return ec == std::errc() && end == s.data() + s.size();
}

bool ParseInt64(absl::string_view s, int64_t* value) {
  s = StripPlus(s);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), *value);
  return ec == std::errc() && end == s.data() + s.size();
}

void SplitFields(absl::string_view line, std::vector<absl::string_view>* fields) {
  fields->clear();
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && IsSpace(line[i])) ++i;
    const size_t start = i;
    while (i < line.size() && !IsSpace(line[i])) ++i;
    if (i > start) fields->push_back(line.substr(start, i - start));
  }
}

// Next line with content once '#' comments are removed (OFF, OBJ).
bool NextDataLine(LineReader& in, std::vector<absl::string_view>* fields) {
  absl::string_view line;
  while (in.Next(&line)) {
    SplitFields(line.substr(0, line.find('#')), fields);
    if (!fields->empty()) return true;
  }
  return false;
}

absl::Status LineError(int64_t line, absl::string_view message) {
  return absl::InvalidArgumentError(absl::StrCat("line ", line, ": ", message));
}

uint64_t LoadUnsigned(const char* p, int size, bool big_endian) {
  uint64_t v = 0;
  for (int i = 0; i < size; ++i) v = (v << 8) | static_cast<unsigned char>(p[big_endian ? i : size - 1 - i]);
  return v;
}

void AppendLittleEndian(std::string* out, uint64_t v, int size) {
  for (int i = 0; i < size; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

float FloatFromBits(uint32_t bits) {
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

uint32_t BitsOfFloat(float f) {
  uint32_t bits;
  std::memcpy(&bits, &f, sizeof bits);
  return bits;
}

uint64_t BitsOfDouble(double d) {
  uint64_t bits;
  std::memcpy(&bits, &d, sizeof bits);
  return bits;
}

}  // namespace mesh_io_internal
}  // namespace meshae
