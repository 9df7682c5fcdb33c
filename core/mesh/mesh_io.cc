// Mesh files are parsed and written here, not by OpenMesh's IO module, although OpenMesh 9.0 is linked. Measured
// on Debian 12's libopenmesh 9.0 (PolyMesh with double points, Options default or Binary):
//   - Precision: every reader (OFF, OBJ, PLY ascii and binary, even "property double") and every writer stores
//     coordinates as float32; the OBJ writer also prints fixed-point ("%.17f"), so 1e-20 is written as 0. A
//     double mesh cannot round-trip through it.
//   - Hostile input: an OFF header "1000000000 1000000000 0", a negative count, or a face line "2000000000 0 1 2"
//     (or "-5 ..."), and a binary PLY with a huge element count or an int list count of 2e9 all make it allocate
//     from the declared number and die of std::bad_alloc (or take the machine's memory) in a file of 30 bytes.
//   - Silent corruption: an OFF coordinate that is not a number ("abc", "nan"), or "abc" in ascii STL, leaves the
//     vertex uninitialised and read_mesh returns true; ascii STL turns "nan" and "inf" into 0 and "1e999" into
//     FLT_MAX; an OBJ "v nan 0 0" line is skipped, shifting every later index; truncated OFF and ascii STL files
//     read as shorter meshes with success.
//   - Silent loss: faces with an out-of-range index (OFF, OBJ, PLY), a zero OBJ index, a repeated vertex, or
//     fewer than three corners are dropped with a message on omerr, and read_mesh returns true; a non-manifold
//     ("complex edge") or duplicate face is kept but detached from its neighbours by duplicating its vertices.
// So every format below is read from a size-capped buffer by a strict parser that either returns every face of
// the file or an error naming the line (or byte) and the value, and writers print doubles with
// MeshWriteOptions::ascii_precision significant digits. The result is then validated like any other input.
#include "core/mesh/mesh_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string_view>
#include <unordered_map>
#include <utility>

#include <Eigen/Geometry>

#include "absl/strings/ascii.h"
#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/string_view.h"
#include "core/common/status_macros.h"
#include "spdlog/spdlog.h"

namespace meshae {
namespace {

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

// Fans each polygon from its first corner (exact for convex polygons). Counts are checked before F is allocated:
// a file of many large polygons must not allocate past the caps.
absl::StatusOr<TriMesh> Triangulate(const PolygonSoup& soup, const MeshLimits& limits, int64_t* polygons_triangulated) {
  int64_t triangles = 0, polygons = 0;
  for (int64_t p = 0; p < soup.num_polygons(); ++p) {
    const int64_t n = soup.offsets[p + 1] - soup.offsets[p];
    triangles += n - 2;
    if (n > 3) ++polygons;
  }
  if (soup.num_vertices() > limits.max_vertices) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("%d vertices exceed the limit of %d", soup.num_vertices(), limits.max_vertices));
  }
  if (triangles > limits.max_faces) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("%d triangles exceed the limit of %d", triangles, limits.max_faces));
  }
  TriMesh mesh;
  mesh.V = Eigen::Map<const VertexMatrix>(soup.xyz.data(), soup.num_vertices(), 3);
  mesh.F.resize(triangles, 3);
  int64_t t = 0;
  for (int64_t p = 0; p < soup.num_polygons(); ++p) {
    const int* c = soup.corners.data() + soup.offsets[p];
    const int64_t n = soup.offsets[p + 1] - soup.offsets[p];
    for (int64_t k = 1; k + 1 < n; ++k) mesh.F.row(t++) << c[0], c[k], c[k + 1];
  }
  *polygons_triangulated = polygons;
  return mesh;
}

// ---------------------------------------------------------------------------------------------------------------
// Text scanning.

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

// std::from_chars is locale-independent and reports overflow, but does not accept a leading '+'.
absl::string_view StripPlus(absl::string_view s) {
  return s.size() > 1 && s[0] == '+' && s[1] != '+' && s[1] != '-' ? s.substr(1) : s;
}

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

absl::Status LineError(int64_t line, absl::string_view message) {
  return absl::InvalidArgumentError(absl::StrCat("line ", line, ": ", message));
}

// ---------------------------------------------------------------------------------------------------------------
// OFF: "[ST][C][N]OFF", counts "#V #F [#E]", one vertex per line ("x y z" and the optional normal, colour and
// texture coordinate the prefix announces), one face per line ("n i_1 .. i_n" and an optional colour). Records are
// read line by line so that the optional values cannot be mistaken for the next record, and their number is
// checked so that a file with several records on one line is refused rather than misread.

struct OffLayout {
  int vertex_extra = 0;       // values after x y z that the prefix requires (normal 3, texture coordinate 2)
  bool vertex_color = false;  // plus 1, 3 or 4 colour values
};

bool ColorCountOk(int64_t n) { return n == 1 || n == 3 || n == 4; }  // colour-map index, RGB, RGBA

absl::StatusOr<PolygonSoup> ParseOff(absl::string_view text, const MeshLimits& limits) {
  MESHAE_RETURN_IF_ERROR(CheckText(text));
  LineReader in(StripBom(text));
  std::vector<absl::string_view> fields;
  if (!NextDataLine(in, &fields)) return absl::InvalidArgumentError("no OFF header");

  const absl::string_view keyword = fields[0];
  if (keyword.size() < 3 || keyword.substr(keyword.size() - 3) != "OFF") {
    return LineError(in.line_number(), absl::StrCat("expected an OFF header, found ", Quote(keyword)));
  }
  OffLayout layout;
  for (absl::string_view prefix = keyword.substr(0, keyword.size() - 3); !prefix.empty();) {
    if (prefix.substr(0, 2) == "ST") {
      layout.vertex_extra += 2;
      prefix.remove_prefix(2);
    } else if (prefix[0] == 'C') {
      layout.vertex_color = true;
      prefix.remove_prefix(1);
    } else if (prefix[0] == 'N') {
      layout.vertex_extra += 3;
      prefix.remove_prefix(1);
    } else {  // "4OFF", "nOFF": not three-dimensional
      return LineError(in.line_number(), absl::StrCat("unsupported OFF variant ", Quote(keyword)));
    }
  }
  fields.erase(fields.begin());
  if (!fields.empty() && fields[0] == "BINARY") {
    return LineError(in.line_number(), "binary OFF is not supported");
  }
  if (fields.empty() && !NextDataLine(in, &fields)) return absl::InvalidArgumentError("OFF header has no counts");
  int64_t nv = 0, nf = 0, edges = 0;  // the edge count is often 0 or wrong in files, and not needed
  if (fields.size() < 2 || fields.size() > 3 || !ParseInt64(fields[0], &nv) || !ParseInt64(fields[1], &nf) ||
      (fields.size() == 3 && !ParseInt64(fields[2], &edges))) {
    return LineError(in.line_number(), "expected the counts \"#vertices #faces [#edges]\"");
  }
  if (nv < 0 || nf < 0) {
    return LineError(in.line_number(), absl::StrFormat("negative count (%d vertices, %d faces)", nv, nf));
  }
  // The declared counts size the arrays below, so they are checked against the caps and against the bytes
  // left before anything is allocated: a vertex line takes at least 6 bytes ("0 0 0\n"), a face line 8.
  if (nv > limits.max_vertices) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("the OFF header declares %d vertices, over the limit of %d", nv, limits.max_vertices));
  }
  if (nf > limits.max_faces) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("the OFF header declares %d faces, over the limit of %d", nf, limits.max_faces));
  }
  // (The last line may lack its newline, hence left + 1; the second test cannot overflow once the first passed.)
  const int64_t left = static_cast<int64_t>(StripBom(text).size() - in.offset());
  if (nv > (left + 1) / 6 || nf > (left + 1 - 6 * nv) / 8) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "truncated: the OFF header declares %d vertices and %d faces, but only %d bytes follow", nv, nf, left));
  }

  PolygonSoup soup;
  soup.xyz.reserve(3 * nv);
  soup.corners.reserve(3 * nf);
  soup.offsets.reserve(nf + 1);
  for (int64_t v = 0; v < nv; ++v) {
    if (!NextDataLine(in, &fields)) {
      return absl::InvalidArgumentError(absl::StrFormat("truncated: the file ends after %d of %d vertices", v, nv));
    }
    const int64_t extra = static_cast<int64_t>(fields.size()) - 3 - layout.vertex_extra;
    if (extra < 0 || (layout.vertex_color ? !ColorCountOk(extra) : extra != 0)) {
      return LineError(in.line_number(), absl::StrFormat("vertex %d has %d values; %s expects %d%s", v, fields.size(),
                                                         keyword, 3 + layout.vertex_extra,
                                                         layout.vertex_color ? " plus 1, 3 or 4 colour values" : ""));
    }
    for (int c = 0; c < 3; ++c) {
      double x;
      if (!ParseDouble(fields[c], &x)) {
        return LineError(in.line_number(),
                         absl::StrFormat("vertex %d: expected a number, found %s", v, Quote(fields[c])));
      }
      soup.xyz.push_back(x);
    }
  }
  for (int64_t f = 0; f < nf; ++f) {
    if (!NextDataLine(in, &fields)) {
      return absl::InvalidArgumentError(absl::StrFormat("truncated: the file ends after %d of %d faces", f, nf));
    }
    int64_t n = 0;
    if (!ParseInt64(fields[0], &n) || n < 3) {
      return LineError(in.line_number(), absl::StrFormat("face %d: expected a corner count of at least 3, found %s", f,
                                                         Quote(fields[0])));
    }
    const int64_t extra = static_cast<int64_t>(fields.size()) - 1 - n;
    if (extra < 0 || (extra != 0 && !ColorCountOk(extra))) {
      return LineError(in.line_number(), absl::StrFormat("face %d declares %d corners but its line has %d values", f, n,
                                                         fields.size() - 1));
    }
    for (int64_t k = 1; k <= n; ++k) {
      int64_t index = 0;
      if (!ParseInt64(fields[k], &index)) {
        return LineError(in.line_number(),
                         absl::StrFormat("face %d: expected a vertex index, found %s", f, Quote(fields[k])));
      }
      if (index < 0 || index >= nv) {
        return LineError(in.line_number(),
                         absl::StrFormat("face %d refers to vertex %d; the file has %d vertices", f, index, nv));
      }
      soup.corners.push_back(static_cast<int>(index));
    }
    soup.EndPolygon();
  }
  if (NextDataLine(in, &fields)) {
    return LineError(in.line_number(), absl::StrCat("unexpected ", Quote(fields[0]), " after the last face"));
  }
  return soup;
}

// ---------------------------------------------------------------------------------------------------------------
// OBJ: "v x y z [w | r g b]" and "f i[/t[/n]] ...", 1-based, negative = relative to the vertices read so far.
// Other statements (vt, vn, g, o, s, usemtl, mtllib, l, ...) carry nothing a TriMesh holds and are skipped.
// Faces must refer to vertices defined before them, as the format's relative indices assume.

absl::StatusOr<PolygonSoup> ParseObj(absl::string_view text, const MeshLimits& limits) {
  MESHAE_RETURN_IF_ERROR(CheckText(text));
  LineReader in(StripBom(text));
  std::vector<absl::string_view> fields;
  PolygonSoup soup;
  while (NextDataLine(in, &fields)) {
    if (fields[0] == "v") {
      if (fields.size() < 4) return LineError(in.line_number(), "a vertex needs three coordinates");
      if (soup.num_vertices() >= limits.max_vertices) {
        return absl::ResourceExhaustedError(
            absl::StrFormat("line %d: more than %d vertices", in.line_number(), limits.max_vertices));
      }
      for (int c = 1; c <= 3; ++c) {
        double x;
        if (!ParseDouble(fields[c], &x)) {
          return LineError(in.line_number(), absl::StrCat("expected a number, found ", Quote(fields[c])));
        }
        soup.xyz.push_back(x);
      }
    } else if (fields[0] == "f") {
      if (fields.size() < 4) {
        return LineError(in.line_number(), absl::StrFormat("a face needs 3 corners, found %d", fields.size() - 1));
      }
      const int64_t nv = soup.num_vertices();
      for (size_t k = 1; k < fields.size(); ++k) {
        const absl::string_view corner = fields[k].substr(0, fields[k].find('/'));
        int64_t index = 0;
        if (!ParseInt64(corner, &index) || index == 0) {
          return LineError(in.line_number(), absl::StrCat("expected a vertex index, found ", Quote(fields[k])));
        }
        const int64_t resolved = index > 0 ? index - 1 : nv + index;
        if (resolved < 0 || resolved >= nv) {
          return LineError(in.line_number(),
                           absl::StrFormat("face %d refers to vertex %d; %d vertices are defined before it",
                                           soup.num_polygons(), index, nv));
        }
        soup.corners.push_back(static_cast<int>(resolved));
      }
      soup.EndPolygon();
    }
  }
  return soup;
}

// ---------------------------------------------------------------------------------------------------------------
// Binary helpers: explicit byte order, independent of the host's.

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

// ---------------------------------------------------------------------------------------------------------------
// STL. Binary when the size is exactly 84 + 50 * (the count at offset 80), as the format defines it (binary
// headers may start with "solid" too); ascii when it starts with "solid"; anything else is refused.
//
// STL lists every triangle with its own three corners. They are merged into shared vertices when their
// coordinates are equal as stored (float32 in binary, the printed value in ascii; -0 equals 0), which is what
// OpenMesh's reader does too (its epsilon is FLT_MIN). So a mesh written as STL comes back with its topology,
// except that distinct vertices at one position (a cut seam) are fused, vertices in no face are lost, and in
// binary STL vertices closer than float32 resolution are fused.

struct CornerKey {
  double x, y, z;
  bool operator==(const CornerKey& o) const { return x == o.x && y == o.y && z == o.z; }
};

struct CornerKeyHash {
  static uint64_t Mix(uint64_t h) {  // splitmix64 finaliser: float bit patterns have long runs of zero bits
    h ^= h >> 30;
    h *= 0xbf58476d1ce4e5b9ULL;
    h ^= h >> 27;
    h *= 0x94d049bb133111ebULL;
    return h ^ (h >> 31);
  }
  size_t operator()(const CornerKey& k) const {
    // + 0.0 turns -0 into +0 so that the two, which compare equal, hash equal.
    return Mix(BitsOfDouble(k.x + 0.0) ^ Mix(BitsOfDouble(k.y + 0.0) ^ Mix(BitsOfDouble(k.z + 0.0))));
  }
};

class CornerMerger {
 public:
  explicit CornerMerger(PolygonSoup* soup) : soup_(soup) {}

  // NaN never equals itself, so each NaN corner stays a vertex of its own (and validation refuses it).
  void Add(double x, double y, double z) {
    const auto [it, inserted] = index_.try_emplace(CornerKey{x, y, z}, static_cast<int>(soup_->num_vertices()));
    if (inserted) soup_->xyz.insert(soup_->xyz.end(), {x, y, z});
    soup_->corners.push_back(it->second);
  }

 private:
  PolygonSoup* soup_;
  std::unordered_map<CornerKey, int, CornerKeyHash> index_;
};

constexpr size_t kStlHeaderBytes = 84;    // 80-byte comment, uint32 triangle count
constexpr size_t kStlTriangleBytes = 50;  // normal, 3 corners (12 float32), uint16 attribute

absl::StatusOr<PolygonSoup> ParseBinaryStl(absl::string_view bytes, const MeshLimits& limits) {
  const int64_t n = static_cast<int64_t>((bytes.size() - kStlHeaderBytes) / kStlTriangleBytes);
  if (n > limits.max_faces) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("the STL file holds %d triangles, over the limit of %d", n, limits.max_faces));
  }
  PolygonSoup soup;
  soup.corners.reserve(3 * n);
  soup.offsets.reserve(n + 1);
  CornerMerger merger(&soup);
  for (int64_t t = 0; t < n; ++t) {
    const char* corner = bytes.data() + kStlHeaderBytes + t * kStlTriangleBytes + 12;  // after the normal
    for (int k = 0; k < 3; ++k, corner += 12) {
      merger.Add(FloatFromBits(LoadUnsigned(corner, 4, false)), FloatFromBits(LoadUnsigned(corner + 4, 4, false)),
                 FloatFromBits(LoadUnsigned(corner + 8, 4, false)));
    }
    soup.EndPolygon();
  }
  return soup;
}

// solid [name] { facet normal nx ny nz outer loop (vertex x y z){3,} endloop endfacet }* endsolid [name], repeated.
// A loop of more than three vertices is a polygon and is fan-triangulated like one.
absl::StatusOr<PolygonSoup> ParseAsciiStl(absl::string_view text, const MeshLimits& limits) {
  MESHAE_RETURN_IF_ERROR(CheckText(text));
  TokenReader in(text);
  PolygonSoup soup;
  CornerMerger merger(&soup);
  auto expect = [&](absl::string_view word) -> absl::Status {
    const absl::string_view token = in.Next();
    if (token == word) return absl::OkStatus();
    return LineError(in.line_number(), absl::StrCat("expected '", word, "', found ", QuoteOrEnd(token)));
  };
  bool in_solid = false;
  for (absl::string_view token = in.Next(); !token.empty(); token = in.Next()) {
    if (!in_solid) {
      if (token != "solid") return LineError(in.line_number(), absl::StrCat("expected 'solid', found ", Quote(token)));
      in.SkipRestOfLine();  // the solid's name
      in_solid = true;
      continue;
    }
    if (token == "endsolid") {
      in.SkipRestOfLine();
      in_solid = false;
      continue;
    }
    if (token != "facet") return LineError(in.line_number(), absl::StrCat("expected 'facet', found ", Quote(token)));
    if (soup.num_polygons() >= limits.max_faces) {
      return absl::ResourceExhaustedError(
          absl::StrFormat("line %d: more than %d facets", in.line_number(), limits.max_faces));
    }
    MESHAE_RETURN_IF_ERROR(expect("normal"));
    for (int c = 0; c < 3; ++c) in.Next();  // recomputed from the corners by whoever needs it
    MESHAE_RETURN_IF_ERROR(expect("outer"));
    MESHAE_RETURN_IF_ERROR(expect("loop"));
    int corners = 0;
    for (token = in.Next(); token == "vertex"; token = in.Next(), ++corners) {
      double p[3];
      for (double& x : p) {
        const absl::string_view value = in.Next();
        if (!ParseDouble(value, &x)) {
          return LineError(in.line_number(), absl::StrCat("expected a number, found ", QuoteOrEnd(value)));
        }
      }
      merger.Add(p[0], p[1], p[2]);
    }
    if (token != "endloop") {
      return LineError(in.line_number(), absl::StrCat("expected 'vertex' or 'endloop', found ", QuoteOrEnd(token)));
    }
    if (corners < 3) return LineError(in.line_number(), absl::StrFormat("a facet has %d vertices", corners));
    MESHAE_RETURN_IF_ERROR(expect("endfacet"));
    soup.EndPolygon();
  }
  if (in_solid) return absl::InvalidArgumentError("truncated: the file ends inside a solid (no 'endsolid')");
  return soup;
}

absl::StatusOr<PolygonSoup> ParseStl(absl::string_view bytes, const MeshLimits& limits) {
  if (bytes.size() >= kStlHeaderBytes) {
    const uint64_t n = LoadUnsigned(bytes.data() + 80, 4, false);
    if (kStlHeaderBytes + kStlTriangleBytes * n == bytes.size()) return ParseBinaryStl(bytes, limits);
  }
  size_t start = 0;
  while (start < bytes.size() && IsSpace(bytes[start])) ++start;
  if (bytes.substr(start, 5) == "solid") return ParseAsciiStl(bytes, limits);
  if (bytes.size() < kStlHeaderBytes) {
    return absl::InvalidArgumentError(
        absl::StrFormat("not an STL file: %d bytes, too short for binary STL, and no 'solid' keyword", bytes.size()));
  }
  const uint64_t n = LoadUnsigned(bytes.data() + 80, 4, false);
  return absl::InvalidArgumentError(absl::StrFormat(
      "not an STL file: binary STL declaring %d triangles would have %d bytes, the file has %d, and it does not "
      "start with 'solid'",
      n, kStlHeaderBytes + kStlTriangleBytes * n, bytes.size()));
}

// ---------------------------------------------------------------------------------------------------------------
// PLY (ascii, binary little- and big-endian): a "vertex" element with x, y, z and a "face" element with a list
// "vertex_indices" (or "vertex_index"), any property types; other elements and properties are read and skipped.

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

struct PlyTypeInfo {
  const char* name;
  const char* alias;
  PlyType type;
  int size;
  bool integer;
  double min, max;  // for checking ascii integers
};

constexpr PlyTypeInfo kPlyTypes[] = {
    {"char", "int8", PlyType::kInt8, 1, true, -128.0, 127.0},
    {"uchar", "uint8", PlyType::kUint8, 1, true, 0.0, 255.0},
    {"short", "int16", PlyType::kInt16, 2, true, -32768.0, 32767.0},
    {"ushort", "uint16", PlyType::kUint16, 2, true, 0.0, 65535.0},
    {"int", "int32", PlyType::kInt32, 4, true, -2147483648.0, 2147483647.0},
    {"uint", "uint32", PlyType::kUint32, 4, true, 0.0, 4294967295.0},
    {"float", "float32", PlyType::kFloat32, 4, false, 0, 0},
    {"double", "float64", PlyType::kFloat64, 8, false, 0, 0},
};

const PlyTypeInfo& Info(PlyType type) { return kPlyTypes[static_cast<int>(type)]; }

bool ParsePlyType(absl::string_view name, PlyType* type) {
  for (const PlyTypeInfo& info : kPlyTypes) {
    if (name == info.name || name == info.alias) {
      *type = info.type;
      return true;
    }
  }
  return false;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  // of the value, or of the list's items
  bool list = false;
  PlyType count_type = PlyType::kUint8;
};

struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> properties;
};

enum class PlyEncoding { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

struct PlyHeader {
  PlyEncoding encoding = PlyEncoding::kAscii;
  std::vector<PlyElement> elements;
  size_t body_offset = 0;
  int64_t body_line = 0;  // line number of the body's start, for ascii error messages
  // Where the mesh is: element indices, property indices within them.
  int vertex_element = -1, face_element = -1;
  int axis_property[3] = {-1, -1, -1};
  int index_property = -1;
};

absl::StatusOr<PlyHeader> ParsePlyHeader(absl::string_view bytes) {
  LineReader in(bytes);
  absl::string_view line;
  if (!in.Next(&line) || line != "ply") return absl::InvalidArgumentError("not a PLY file (no 'ply' first line)");
  PlyHeader header;
  bool have_format = false, ended = false;
  std::vector<absl::string_view> f;
  while (!ended && in.Next(&line)) {
    SplitFields(line, &f);
    if (f.empty() || f[0] == "comment" || f[0] == "obj_info") continue;
    if (f[0] == "format") {
      if (f.size() != 3 || f[2] != "1.0") return LineError(in.line_number(), "expected 'format <encoding> 1.0'");
      if (f[1] == "ascii") {
        header.encoding = PlyEncoding::kAscii;
      } else if (f[1] == "binary_little_endian") {
        header.encoding = PlyEncoding::kBinaryLittleEndian;
      } else if (f[1] == "binary_big_endian") {
        header.encoding = PlyEncoding::kBinaryBigEndian;
      } else {
        return LineError(in.line_number(), absl::StrCat("unknown PLY encoding ", Quote(f[1])));
      }
      have_format = true;
    } else if (f[0] == "element") {
      PlyElement element;
      if (f.size() != 3 || !ParseInt64(f[2], &element.count) || element.count < 0) {
        return LineError(in.line_number(), "expected 'element <name> <count>'");
      }
      element.name = std::string(f[1]);
      header.elements.push_back(std::move(element));
    } else if (f[0] == "property") {
      if (header.elements.empty()) return LineError(in.line_number(), "a property before any element");
      PlyProperty property;
      bool ok;
      if (f.size() == 5 && f[1] == "list") {
        property.list = true;
        ok = ParsePlyType(f[2], &property.count_type) && Info(property.count_type).integer &&
             ParsePlyType(f[3], &property.type);
      } else {
        ok = f.size() == 3 && ParsePlyType(f[1], &property.type);
      }
      if (!ok) {
        return LineError(in.line_number(),
                         "expected 'property <type> <name>' or 'property list <integer type> <type> <name>'");
      }
      property.name = std::string(f.back());
      header.elements.back().properties.push_back(std::move(property));
    } else if (f[0] == "end_header") {
      ended = true;
    } else {
      return LineError(in.line_number(), absl::StrCat("unexpected ", Quote(f[0]), " in the PLY header"));
    }
  }
  if (!ended) return absl::InvalidArgumentError("the PLY header has no 'end_header' line");
  if (!have_format) return absl::InvalidArgumentError("the PLY header has no 'format' line");
  header.body_offset = in.offset();
  header.body_line = in.line_number() + 1;

  for (int e = 0; e < static_cast<int>(header.elements.size()); ++e) {
    const PlyElement& element = header.elements[e];
    int* slot = nullptr;
    if (element.name == "vertex") slot = &header.vertex_element;
    if (element.name == "face") slot = &header.face_element;
    if (slot == nullptr) continue;
    if (*slot >= 0) return absl::InvalidArgumentError(absl::StrCat("two '", element.name, "' elements"));
    *slot = e;
    for (int p = 0; p < static_cast<int>(element.properties.size()); ++p) {
      const PlyProperty& property = element.properties[p];
      if (slot == &header.vertex_element && !property.list && property.name.size() == 1 && property.name[0] >= 'x' &&
          property.name[0] <= 'z') {
        header.axis_property[property.name[0] - 'x'] = p;
      }
      if (slot == &header.face_element && property.list &&
          (property.name == "vertex_indices" || property.name == "vertex_index")) {
        if (!Info(property.type).integer) {
          return absl::InvalidArgumentError(
              absl::StrCat("face indices of type '", Info(property.type).name, "'; an integer type is required"));
        }
        header.index_property = p;
      }
    }
  }
  if (header.vertex_element < 0 || header.axis_property[0] < 0 || header.axis_property[1] < 0 ||
      header.axis_property[2] < 0) {
    return absl::InvalidArgumentError("the PLY header has no 'vertex' element with properties x, y and z");
  }
  if (header.face_element < 0 || header.index_property < 0) {
    return absl::InvalidArgumentError(
        "the PLY header has no 'face' element with a 'vertex_indices' list (a point cloud is not a mesh)");
  }
  return header;
}

// Declared counts size the arrays, so they are checked before the body is read: against the caps, and against
// the body's size (every value takes at least its binary size, or one character in ascii).
absl::Status CheckPlyCounts(const PlyHeader& header, int64_t body_bytes, const MeshLimits& limits) {
  const int64_t nv = header.elements[header.vertex_element].count;
  const int64_t nf = header.elements[header.face_element].count;
  if (nv > limits.max_vertices) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("the PLY header declares %d vertices, over the limit of %d", nv, limits.max_vertices));
  }
  if (nf > limits.max_faces) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("the PLY header declares %d faces, over the limit of %d", nf, limits.max_faces));
  }
  int64_t needed = 0;
  for (const PlyElement& element : header.elements) {
    int64_t per_element = 0;
    for (const PlyProperty& property : element.properties) {
      per_element +=
          header.encoding != PlyEncoding::kAscii ? Info(property.list ? property.count_type : property.type).size : 1;
    }
    if (per_element > 0 && element.count > (body_bytes - needed) / per_element) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "truncated: the PLY header declares %d '%s' elements of at least %d bytes each; the body has %d bytes",
          element.count, element.name, per_element, body_bytes));
    }
    needed += element.count * per_element;
  }
  return absl::OkStatus();
}

// Value sources for ReadPlyBody. Their errors say what went wrong; ReadPlyBody adds the element and Where().
class PlyAsciiSource {
 public:
  PlyAsciiSource(absl::string_view body, int64_t first_line) : in_(body, first_line) {}

  // Ascii values are taken as printed: a "float" property written with 17 digits keeps all of them.
  absl::Status Read(PlyType type, double* value) {
    const absl::string_view token = in_.Next();
    if (token.empty()) return absl::InvalidArgumentError("unexpected end of the file");
    const PlyTypeInfo& info = Info(type);
    if (info.integer) {
      int64_t i = 0;
      if (!ParseInt64(token, &i) || i < info.min || i > info.max) {
        return absl::InvalidArgumentError(absl::StrCat("expected a ", info.name, ", found ", Quote(token)));
      }
      *value = static_cast<double>(i);
    } else if (!ParseDouble(token, value)) {
      return absl::InvalidArgumentError(absl::StrCat("expected a number, found ", Quote(token)));
    }
    return absl::OkStatus();
  }
  absl::Status Skip(PlyType type, int64_t n) {
    for (double ignored; n > 0; --n) MESHAE_RETURN_IF_ERROR(Read(type, &ignored));
    return absl::OkStatus();
  }
  // Every value takes a character and a separator.
  bool CanHold(PlyType, int64_t n) const { return n <= static_cast<int64_t>(in_.remaining() + 1) / 2; }
  absl::Status Finish() {
    const absl::string_view token = in_.Next();
    if (token.empty()) return absl::OkStatus();
    return LineError(in_.line_number(), absl::StrCat("unexpected ", Quote(token), " after the last element"));
  }
  std::string Where() const { return absl::StrCat("line ", in_.line_number()); }

 private:
  TokenReader in_;
};

class PlyBinarySource {
 public:
  PlyBinarySource(absl::string_view body, bool big_endian) : body_(body), big_endian_(big_endian) {}

  absl::Status Read(PlyType type, double* value) {
    const int size = Info(type).size;
    if (!CanHold(type, 1)) return absl::InvalidArgumentError("unexpected end of the file");
    const uint64_t bits = LoadUnsigned(body_.data() + pos_, size, big_endian_);
    pos_ += size;
    switch (type) {
      case PlyType::kInt8: *value = static_cast<int8_t>(bits); break;
      case PlyType::kUint8: *value = static_cast<uint8_t>(bits); break;
      case PlyType::kInt16: *value = static_cast<int16_t>(bits); break;
      case PlyType::kUint16: *value = static_cast<uint16_t>(bits); break;
      case PlyType::kInt32: *value = static_cast<int32_t>(bits); break;
      case PlyType::kUint32: *value = static_cast<uint32_t>(bits); break;
      case PlyType::kFloat32: *value = FloatFromBits(static_cast<uint32_t>(bits)); break;
      case PlyType::kFloat64: std::memcpy(value, &bits, sizeof *value); break;
    }
    return absl::OkStatus();
  }
  absl::Status Skip(PlyType type, int64_t n) {
    if (!CanHold(type, n)) return absl::InvalidArgumentError("unexpected end of the file");
    pos_ += n * Info(type).size;
    return absl::OkStatus();
  }
  bool CanHold(PlyType type, int64_t n) const {
    return n <= static_cast<int64_t>((body_.size() - pos_) / Info(type).size);
  }
  absl::Status Finish() const {
    if (pos_ == body_.size()) return absl::OkStatus();
    return absl::InvalidArgumentError(absl::StrFormat("%d bytes after the last element", body_.size() - pos_));
  }
  std::string Where() const { return absl::StrCat("body byte ", pos_); }

 private:
  absl::string_view body_;
  bool big_endian_;
  size_t pos_ = 0;
};

template <class Source>
absl::Status ReadPlyBody(const PlyHeader& header, Source& in, PolygonSoup* soup) {
  const PlyElement& vertices = header.elements[header.vertex_element];
  const int64_t nv = vertices.count;
  soup->xyz.resize(3 * nv);
  std::vector<int> axis_of(vertices.properties.size(), -1);
  for (int axis = 0; axis < 3; ++axis) axis_of[header.axis_property[axis]] = axis;

  for (int e = 0; e < static_cast<int>(header.elements.size()); ++e) {
    const PlyElement& element = header.elements[e];
    int64_t i = 0;
    auto fail = [&](const absl::Status& status) {
      return absl::Status(status.code(), absl::StrCat(element.name, " ", i, " (", in.Where(), "): ", status.message()));
    };
    for (; i < element.count && !element.properties.empty(); ++i) {
      for (int p = 0; p < static_cast<int>(element.properties.size()); ++p) {
        const PlyProperty& property = element.properties[p];
        double value = 0;
        if (!property.list) {
          if (absl::Status s = in.Read(property.type, &value); !s.ok()) return fail(s);
          if (e == header.vertex_element && axis_of[p] >= 0) soup->xyz[3 * i + axis_of[p]] = value;
          continue;
        }
        if (absl::Status s = in.Read(property.count_type, &value); !s.ok()) return fail(s);
        const int64_t n = static_cast<int64_t>(value);
        // Checked before the loop below so that a hostile count cannot grow `corners` past the file's size.
        if (n < 0 || !in.CanHold(property.type, n)) {
          return fail(absl::InvalidArgumentError(
              absl::StrFormat("list '%s' of %d items does not fit in the rest of the file", property.name, n)));
        }
        if (e != header.face_element || p != header.index_property) {
          if (absl::Status s = in.Skip(property.type, n); !s.ok()) return fail(s);
          continue;
        }
        if (n < 3) return fail(absl::InvalidArgumentError(absl::StrFormat("a face has %d corners", n)));
        for (int64_t k = 0; k < n; ++k) {
          if (absl::Status s = in.Read(property.type, &value); !s.ok()) return fail(s);
          if (value < 0 || value >= nv) {
            return fail(absl::InvalidArgumentError(
                absl::StrFormat("refers to vertex %d; the file has %d vertices", static_cast<int64_t>(value), nv)));
          }
          soup->corners.push_back(static_cast<int>(value));
        }
        soup->EndPolygon();
      }
    }
  }
  return in.Finish();
}

absl::StatusOr<PolygonSoup> ParsePly(absl::string_view bytes, const MeshLimits& limits) {
  MESHAE_ASSIGN_OR_RETURN(const PlyHeader header, ParsePlyHeader(bytes));
  const absl::string_view body = bytes.substr(header.body_offset);
  MESHAE_RETURN_IF_ERROR(CheckPlyCounts(header, static_cast<int64_t>(body.size()), limits));
  PolygonSoup soup;
  soup.offsets.reserve(header.elements[header.face_element].count + 1);
  if (header.encoding == PlyEncoding::kAscii) {
    MESHAE_RETURN_IF_ERROR(CheckText(body));
    PlyAsciiSource in(body, header.body_line);
    MESHAE_RETURN_IF_ERROR(ReadPlyBody(header, in, &soup));
  } else {
    PlyBinarySource in(body, header.encoding == PlyEncoding::kBinaryBigEndian);
    MESHAE_RETURN_IF_ERROR(ReadPlyBody(header, in, &soup));
  }
  return soup;
}

// ---------------------------------------------------------------------------------------------------------------
// Files.

class FileDescriptor {
 public:
  explicit FileDescriptor(int fd) : fd_(fd) {}
  FileDescriptor(const FileDescriptor&) = delete;
  FileDescriptor& operator=(const FileDescriptor&) = delete;
  ~FileDescriptor() {
    if (fd_ >= 0) ::close(fd_);
  }
  int get() const { return fd_; }
  // close() reports write-back errors (e.g. on NFS), so writers call it rather than rely on the destructor.
  int Close() {
    const int rc = ::close(fd_);
    fd_ = -1;
    return rc;
  }

 private:
  int fd_;
};

absl::StatusOr<std::string> ReadFileCapped(const std::string& path, int64_t max_bytes) {
  FileDescriptor fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) return absl::ErrnoToStatus(errno, absl::StrCat("cannot open ", path));
  struct stat st;
  if (::fstat(fd.get(), &st) != 0) return absl::ErrnoToStatus(errno, absl::StrCat("cannot stat ", path));
  if (!S_ISREG(st.st_mode)) return absl::InvalidArgumentError(absl::StrCat(path, ": not a regular file"));
  if (st.st_size > max_bytes) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("%s: %d bytes, over the limit of %d", path, static_cast<int64_t>(st.st_size), max_bytes));
  }
  std::string bytes(static_cast<size_t>(st.st_size), '\0');
  size_t got = 0;
  while (got < bytes.size()) {
    const ssize_t n = ::read(fd.get(), bytes.data() + got, bytes.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return absl::ErrnoToStatus(errno, absl::StrCat("cannot read ", path));
    if (n == 0) break;  // the file shrank since fstat
    got += static_cast<size_t>(n);
  }
  bytes.resize(got);
  return bytes;
}

// Writes to a new file beside `path` and renames it over `path`, so that a failed or interrupted write never
// leaves a partial mesh file behind (rename within a directory is atomic).
absl::Status WriteFileAtomically(const std::string& path, absl::string_view bytes) {
  static std::atomic<uint64_t> counter{0};
  std::string temp;
  int raw_fd = -1;
  while (raw_fd < 0) {
    temp = absl::StrCat(path, ".tmp-", ::getpid(), "-", counter.fetch_add(1));
    raw_fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (raw_fd < 0 && errno != EEXIST) {
      return absl::ErrnoToStatus(errno, absl::StrCat("cannot create a temporary file for ", path));
    }
  }
  FileDescriptor fd(raw_fd);
  auto fail = [&](absl::string_view what) {
    const absl::Status status = absl::ErrnoToStatus(errno, absl::StrCat("cannot ", what, " ", path));
    ::unlink(temp.c_str());
    return status;
  };
  for (size_t done = 0; done < bytes.size();) {
    const ssize_t n = ::write(fd.get(), bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return fail("write");
    done += static_cast<size_t>(n);
  }
  // Without fsync a crash shortly after the rename can leave an empty file under the final name.
  if (::fsync(fd.get()) != 0) return fail("flush");
  if (fd.Close() != 0) return fail("close");
  if (::rename(temp.c_str(), path.c_str()) != 0) return fail("rename the temporary file to");
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------------------------------
// Writers.

// Writers produce only files that ReadMesh accepts: nothing to write, NaN or a dangling index is refused here
// rather than discovered when the file is read back.
absl::Status CheckWritable(const TriMesh& mesh) {
  if (mesh.empty()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("cannot write an empty mesh (%d vertices, %d faces)", mesh.num_vertices(), mesh.num_faces()));
  }
  for (int64_t v = 0; v < mesh.num_vertices(); ++v) {
    if (!mesh.V.row(v).allFinite()) {
      return absl::InvalidArgumentError(absl::StrFormat("vertex %d has a non-finite coordinate", v));
    }
  }
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (mesh.F(f, k) < 0 || mesh.F(f, k) >= mesh.num_vertices()) {
        return absl::InvalidArgumentError(
            absl::StrFormat("face %d refers to vertex %d, outside [0, %d)", f, mesh.F(f, k), mesh.num_vertices()));
      }
    }
  }
  return absl::OkStatus();
}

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

std::string EncodeOff(const TriMesh& mesh, int precision) {
  TextOut out(precision);
  out.Text("OFF\n").Number(mesh.num_vertices()).Text(" ").Number(mesh.num_faces()).Text(" 0\n");
  for (int64_t v = 0; v < mesh.num_vertices(); ++v) out.Vertex(mesh, v).Text("\n");
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    out.Text("3 ").Number(int64_t{mesh.F(f, 0)}).Text(" ").Number(int64_t{mesh.F(f, 1)}).Text(" ");
    out.Number(int64_t{mesh.F(f, 2)}).Text("\n");
  }
  return out.Take();
}

std::string EncodeObj(const TriMesh& mesh, int precision) {
  TextOut out(precision);
  for (int64_t v = 0; v < mesh.num_vertices(); ++v) out.Text("v ").Vertex(mesh, v).Text("\n");
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    out.Text("f ").Number(int64_t{mesh.F(f, 0)} + 1).Text(" ").Number(int64_t{mesh.F(f, 1)} + 1).Text(" ");
    out.Number(int64_t{mesh.F(f, 2)} + 1).Text("\n");
  }
  return out.Take();
}

// Coordinates as double, ascii or binary: PLY can hold them exactly, unlike STL.
std::string EncodePly(const TriMesh& mesh, bool binary, int precision) {
  TextOut out(precision);
  out.Text("ply\nformat ").Text(binary ? "binary_little_endian" : "ascii").Text(" 1.0\ncomment meshae\n");
  out.Text("element vertex ").Number(mesh.num_vertices());
  out.Text("\nproperty double x\nproperty double y\nproperty double z\nelement face ").Number(mesh.num_faces());
  out.Text("\nproperty list uchar int vertex_indices\nend_header\n");
  if (!binary) {
    for (int64_t v = 0; v < mesh.num_vertices(); ++v) out.Vertex(mesh, v).Text("\n");
    for (int64_t f = 0; f < mesh.num_faces(); ++f) {
      out.Text("3 ").Number(int64_t{mesh.F(f, 0)}).Text(" ").Number(int64_t{mesh.F(f, 1)}).Text(" ");
      out.Number(int64_t{mesh.F(f, 2)}).Text("\n");
    }
    return out.Take();
  }
  std::string bytes = out.Take();
  bytes.reserve(bytes.size() + 24 * mesh.num_vertices() + 13 * mesh.num_faces());
  for (int64_t v = 0; v < mesh.num_vertices(); ++v) {
    for (int c = 0; c < 3; ++c) AppendLittleEndian(&bytes, BitsOfDouble(mesh.V(v, c)), 8);
  }
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    bytes.push_back(3);
    for (int k = 0; k < 3; ++k) AppendLittleEndian(&bytes, static_cast<uint32_t>(mesh.F(f, k)), 4);
  }
  return bytes;
}

Eigen::RowVector3d UnitNormal(const TriMesh& mesh, int64_t f) {
  const Eigen::RowVector3d a = mesh.V.row(mesh.F(f, 0));
  const Eigen::RowVector3d n = (mesh.V.row(mesh.F(f, 1)) - a).cross(mesh.V.row(mesh.F(f, 2)) - a);
  const double norm = n.norm();
  return norm > 0 ? Eigen::RowVector3d(n / norm) : Eigen::RowVector3d(Eigen::RowVector3d::Zero());
}

absl::StatusOr<std::string> EncodeStl(const TriMesh& mesh, bool binary, int precision) {
  if (!binary) {
    TextOut out(precision);
    out.Text("solid meshae\n");
    for (int64_t f = 0; f < mesh.num_faces(); ++f) {
      const Eigen::RowVector3d n = UnitNormal(mesh, f);
      out.Text("facet normal ").Number(n(0)).Text(" ").Number(n(1)).Text(" ").Number(n(2));
      out.Text("\nouter loop\n");
      for (int k = 0; k < 3; ++k) out.Text("vertex ").Vertex(mesh, mesh.F(f, k)).Text("\n");
      out.Text("endloop\nendfacet\n");
    }
    out.Text("endsolid meshae\n");
    return out.Take();
  }
  constexpr double kFloatMax = std::numeric_limits<float>::max();
  for (int64_t v = 0; v < mesh.num_vertices(); ++v) {
    if (mesh.V.row(v).cwiseAbs().maxCoeff() > kFloatMax) {
      return absl::InvalidArgumentError(
          absl::StrFormat("vertex %d has a coordinate beyond float32 range, which binary STL cannot hold", v));
    }
  }
  std::string bytes = "meshae binary STL";  // must not start with "solid"
  bytes.resize(80, ' ');
  AppendLittleEndian(&bytes, static_cast<uint64_t>(mesh.num_faces()), 4);
  bytes.reserve(kStlHeaderBytes + kStlTriangleBytes * mesh.num_faces());
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::RowVector3d n = UnitNormal(mesh, f);
    for (int c = 0; c < 3; ++c) AppendLittleEndian(&bytes, BitsOfFloat(static_cast<float>(n(c))), 4);
    for (int k = 0; k < 3; ++k) {
      for (int c = 0; c < 3; ++c) {
        AppendLittleEndian(&bytes, BitsOfFloat(static_cast<float>(mesh.V(mesh.F(f, k), c))), 4);
      }
    }
    AppendLittleEndian(&bytes, 0, 2);  // attribute byte count
  }
  return bytes;
}

absl::Status WithPath(const std::string& path, const absl::Status& status) {
  return absl::Status(status.code(), absl::StrCat(path, ": ", status.message()));
}

int64_t MaxInputBytes(MeshFormat format, const MeshReadOptions& options) {
  return format == MeshFormat::kDraco ? std::min(options.max_file_bytes, options.draco.max_bytes)
                                      : options.max_file_bytes;
}

// ReadMesh and DecodeMesh; `source` names the input in the log.
absl::StatusOr<TriMesh> Decode(absl::string_view bytes, MeshFormat format, const MeshReadOptions& options,
                               MeshReadInfo* info, const std::string& source) {
  if (static_cast<int64_t>(bytes.size()) > MaxInputBytes(format, options)) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("%d bytes, over the limit of %d", bytes.size(), MaxInputBytes(format, options)));
  }
  if (bytes.empty()) return absl::InvalidArgumentError("empty input (0 bytes)");
  const MeshLimits& limits = options.validation.inspect.limits;
  MeshReadInfo read_info;
  absl::StatusOr<TriMesh> mesh;
  if (format == MeshFormat::kDraco) {
    mesh = DecodeDraco(std::string_view(bytes.data(), bytes.size()), options.draco);
  } else {
    absl::StatusOr<PolygonSoup> soup = format == MeshFormat::kOff   ? ParseOff(bytes, limits)
                                       : format == MeshFormat::kObj ? ParseObj(bytes, limits)
                                       : format == MeshFormat::kPly ? ParsePly(bytes, limits)
                                                                    : ParseStl(bytes, limits);
    if (!soup.ok()) return soup.status();
    mesh = Triangulate(*soup, limits, &read_info.polygons_triangulated);
  }
  if (!mesh.ok()) return mesh.status();
  if (read_info.polygons_triangulated > 0) {
    spdlog::warn("{}: fan-triangulated {} polygons with more than 3 corners ({} triangles in all)", source,
                 read_info.polygons_triangulated, mesh->num_faces());
  }
  const absl::Status valid = ValidateMesh(*mesh, options.validation, &read_info.report);
  if (info != nullptr) *info = std::move(read_info);
  if (!valid.ok()) return valid;
  return mesh;
}

}  // namespace

absl::StatusOr<MeshFormat> MeshFormatFromPath(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  const std::string extension = dot == std::string::npos || (slash != std::string::npos && dot < slash)
                                    ? ""
                                    : absl::AsciiStrToLower(path.substr(dot));
  if (extension == ".off") return MeshFormat::kOff;
  if (extension == ".obj") return MeshFormat::kObj;
  if (extension == ".ply") return MeshFormat::kPly;
  if (extension == ".stl") return MeshFormat::kStl;
  if (extension == ".drc") return MeshFormat::kDraco;
  return absl::InvalidArgumentError(absl::StrFormat("%s: unsupported mesh file extension '%s' (supported: %s)", path,
                                                    extension, absl::StrJoin(SupportedMeshExtensions(), " ")));
}

const char* MeshFormatName(MeshFormat format) {
  switch (format) {
    case MeshFormat::kOff: return "OFF";
    case MeshFormat::kObj: return "OBJ";
    case MeshFormat::kPly: return "PLY";
    case MeshFormat::kStl: return "STL";
    case MeshFormat::kDraco: return "Draco";
  }
  return "unknown";
}

std::vector<std::string> SupportedMeshExtensions() { return {".off", ".obj", ".ply", ".stl", ".drc"}; }

absl::StatusOr<TriMesh> DecodeMesh(std::string_view bytes, MeshFormat format, const MeshReadOptions& options,
                                   MeshReadInfo* info) {
  return Decode(absl::string_view(bytes.data(), bytes.size()), format, options, info,
                absl::StrCat(MeshFormatName(format), " input"));
}

absl::StatusOr<TriMesh> ReadMesh(const std::string& path, const MeshReadOptions& options, MeshReadInfo* info) {
  MESHAE_ASSIGN_OR_RETURN(const MeshFormat format, MeshFormatFromPath(path));
  MESHAE_ASSIGN_OR_RETURN(const std::string bytes, ReadFileCapped(path, MaxInputBytes(format, options)));
  absl::StatusOr<TriMesh> mesh = Decode(bytes, format, options, info, path);
  if (!mesh.ok()) return WithPath(path, mesh.status());
  return mesh;
}

absl::StatusOr<std::string> EncodeMesh(const TriMesh& mesh, MeshFormat format, const MeshWriteOptions& options) {
  // 17 significant digits already reproduce every double exactly; more would only print conversion noise.
  if (options.ascii_precision < 1 || options.ascii_precision > 17) {
    return absl::InvalidArgumentError(
        absl::StrFormat("ascii_precision must be in [1, 17], got %d", options.ascii_precision));
  }
  MESHAE_RETURN_IF_ERROR(CheckWritable(mesh));
  switch (format) {
    case MeshFormat::kOff: return EncodeOff(mesh, options.ascii_precision);
    case MeshFormat::kObj: return EncodeObj(mesh, options.ascii_precision);
    case MeshFormat::kPly: return EncodePly(mesh, options.binary, options.ascii_precision);
    case MeshFormat::kStl: return EncodeStl(mesh, options.binary, options.ascii_precision);
    case MeshFormat::kDraco: return EncodeDraco(mesh, options.draco);
  }
  return absl::InvalidArgumentError("unknown mesh format");
}

absl::Status WriteMesh(const std::string& path, const TriMesh& mesh, const MeshWriteOptions& options) {
  MESHAE_ASSIGN_OR_RETURN(const MeshFormat format, MeshFormatFromPath(path));
  absl::StatusOr<std::string> bytes = EncodeMesh(mesh, format, options);
  if (!bytes.ok()) return WithPath(path, bytes.status());
  return WriteFileAtomically(path, *bytes);
}

}  // namespace meshae
