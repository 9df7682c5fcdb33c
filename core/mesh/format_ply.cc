#include "core/mesh/format_ply.h"

#include <cstdint>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/status_macros.h"

namespace meshae {
namespace mesh_io_internal {

// PLY (ascii, binary little- and big-endian): a "vertex" element with x, y, z and a "face" element with a list
// "vertex_indices" (or "vertex_index"), any property types; other elements and properties are read and skipped.

namespace {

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

}  // namespace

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

}  // namespace mesh_io_internal
}  // namespace meshae
