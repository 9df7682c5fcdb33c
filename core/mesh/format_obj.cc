#include "core/mesh/format_obj.h"

#include <cstdint>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/status_macros.h"

namespace meshae {
namespace mesh_io_internal {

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

std::string EncodeObj(const TriMesh& mesh, int precision) {
  TextOut out(precision);
  for (int64_t v = 0; v < mesh.num_vertices(); ++v) out.Text("v ").Vertex(mesh, v).Text("\n");
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    out.Text("f ").Number(int64_t{mesh.F(f, 0)} + 1).Text(" ").Number(int64_t{mesh.F(f, 1)} + 1).Text(" ");
    out.Number(int64_t{mesh.F(f, 2)} + 1).Text("\n");
  }
  return out.Take();
}


}  // namespace mesh_io_internal
}  // namespace meshae
