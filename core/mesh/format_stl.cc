#include "core/mesh/format_stl.h"

#include <cstdint>
#include <limits>
#include <unordered_map>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/status_macros.h"

namespace meshae {
namespace mesh_io_internal {

// STL. Binary when the size is exactly 84 + 50 * (the count at offset 80), as the format defines it (binary
// headers may start with "solid" too); ascii when it starts with "solid"; anything else is refused.
//
// STL lists every triangle with its own three corners. They are merged into shared vertices when their
// coordinates are equal as stored (float32 in binary, the printed value in ascii; -0 equals 0), which is what
// OpenMesh's reader does too (its epsilon is FLT_MIN). So a mesh written as STL comes back with its topology,
// except that distinct vertices at one position (a cut seam) are fused, vertices in no face are lost, and in
// binary STL vertices closer than float32 resolution are fused.

namespace {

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

Eigen::RowVector3d UnitNormal(const TriMesh& mesh, int64_t f) {
  const Eigen::RowVector3d a = mesh.V.row(mesh.F(f, 0));
  const Eigen::RowVector3d n = (mesh.V.row(mesh.F(f, 1)) - a).cross(mesh.V.row(mesh.F(f, 2)) - a);
  const double norm = n.norm();
  return norm > 0 ? Eigen::RowVector3d(n / norm) : Eigen::RowVector3d(Eigen::RowVector3d::Zero());
}

}  // namespace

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

}  // namespace mesh_io_internal
}  // namespace meshae
