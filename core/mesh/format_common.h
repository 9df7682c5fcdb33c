// Internal to core/mesh: shared by the format parsers and writers behind core/mesh/mesh_io.h; nothing outside
// core/mesh includes it.
// What every reader produces (a polygon soup), the text scanning and number parsing the text formats share, the
// error helpers that give their messages one shape, byte-order helpers for the binary formats, and the text
// writer of the ascii formats.
#pragma once

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "core/mesh/tri_mesh.h"

namespace meshae {
namespace mesh_io_internal {

// ---------------------------------------------------------------------------------------------------------------
// What every reader produces: vertices and polygons exactly as listed in the file.

struct PolygonSoup {
  std::vector<double> xyz;             // 3 per vertex
  std::vector<int> corners;            // all polygons' corners, concatenated
  std::vector<int64_t> offsets = {0};  // polygon p is corners[offsets[p], offsets[p + 1])

  int64_t num_vertices() const { return static_cast<int64_t>(xyz.size() / 3); }
  int64_t num_polygons() const { return static_cast<int64_t>(offsets.size()) - 1; }
  void EndPolygon() { offsets.push_back(static_cast<int64_t>(corners.size())); }
};

// ---------------------------------------------------------------------------------------------------------------
// Text scanning.

// The token in single quotes, C-escaped and shortened, for error messages.
std::string Quote(absl::string_view s);

// For a token reader's result, which is empty at the end of the text.
std::string QuoteOrEnd(absl::string_view token);

bool IsSpace(char c);

// Without a leading UTF-8 byte order mark.
absl::string_view StripBom(absl::string_view text);

// A NUL byte never occurs in the text formats; finding one turns "binary garbage" into a clear error instead of
// a parse error somewhere in the middle.
absl::Status CheckText(absl::string_view text);

// Locale-independent; the whole of `s` must be the number (a leading '+' is accepted), and overflow fails.
bool ParseDouble(absl::string_view s, double* value);
bool ParseInt64(absl::string_view s, int64_t* value);

// Lines terminated by "\n" or "\r\n", numbered from 1.
class LineReader {
 public:
  explicit LineReader(absl::string_view text) : text_(text) {}

  bool Next(absl::string_view* line) {
    if (pos_ >= text_.size()) return false;
    size_t end = text_.find('\n', pos_);
    if (end == absl::string_view::npos) end = text_.size();
    *line = text_.substr(pos_, end - pos_);
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    pos_ = end + 1;
    ++line_number_;
    return true;
  }
  int64_t line_number() const { return line_number_; }
  size_t offset() const { return std::min(pos_, text_.size()); }

 private:
  absl::string_view text_;
  size_t pos_ = 0;
  int64_t line_number_ = 0;
};

// Splits `line` at whitespace into `fields` (cleared first).
void SplitFields(absl::string_view line, std::vector<absl::string_view>* fields);

// Next line with content once '#' comments are removed (OFF, OBJ).
bool NextDataLine(LineReader& in, std::vector<absl::string_view>* fields);

// Whitespace-separated tokens across lines (ascii STL and PLY bodies, where line breaks carry no meaning).
class TokenReader {
 public:
  explicit TokenReader(absl::string_view text, int64_t first_line = 1) : text_(text), line_number_(first_line) {}

  // Empty at the end of the text.
  absl::string_view Next() {
    while (pos_ < text_.size() && IsSpace(text_[pos_])) {
      if (text_[pos_] == '\n') ++line_number_;
      ++pos_;
    }
    const size_t start = pos_;
    while (pos_ < text_.size() && !IsSpace(text_[pos_])) ++pos_;
    return text_.substr(start, pos_ - start);
  }
  void SkipRestOfLine() {
    while (pos_ < text_.size() && text_[pos_] != '\n') ++pos_;
  }
  int64_t line_number() const { return line_number_; }
  size_t remaining() const { return text_.size() - pos_; }

 private:
  absl::string_view text_;
  size_t pos_ = 0;
  int64_t line_number_;
};

// InvalidArgument "line <line>: <message>".
absl::Status LineError(int64_t line, absl::string_view message);

// ---------------------------------------------------------------------------------------------------------------
// Binary helpers: explicit byte order, independent of the host's.

uint64_t LoadUnsigned(const char* p, int size, bool big_endian);
void AppendLittleEndian(std::string* out, uint64_t v, int size);
float FloatFromBits(uint32_t bits);
uint32_t BitsOfFloat(float f);
uint64_t BitsOfDouble(double d);

// ---------------------------------------------------------------------------------------------------------------
// Writing the text formats: doubles with a given number of significant digits.

class TextOut {
 public:
  explicit TextOut(int precision) : precision_(precision) {}

  TextOut& Number(double x) {
    char buf[32];  // 17 significant digits, sign, point, exponent
    const auto result = std::to_chars(buf, buf + sizeof buf, x, std::chars_format::general, precision_);
    out_.append(buf, result.ptr);
    return *this;
  }
  TextOut& Number(int64_t i) {
    absl::StrAppend(&out_, i);
    return *this;
  }
  TextOut& Text(absl::string_view s) {
    out_.append(s.data(), s.size());
    return *this;
  }
  TextOut& Vertex(const TriMesh& mesh, int64_t v) {
    return Number(mesh.V(v, 0)).Text(" ").Number(mesh.V(v, 1)).Text(" ").Number(mesh.V(v, 2));
  }
  std::string Take() { return std::move(out_); }

 private:
  int precision_;
  std::string out_;
};

}  // namespace mesh_io_internal
}  // namespace meshae
