#include "core/mesh/format_off.h"

#include <cstdint>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/status_macros.h"

namespace meshae {
namespace mesh_io_internal {

// OFF: "[ST][C][N]OFF", counts "#V #F [#E]", one vertex per line ("x y z" and the optional normal, colour and
// texture coordinate the prefix announces), one face per line ("n i_1 .. i_n" and an optional colour). Records are
// read line by line so that the optional values cannot be mistaken for the next record, and their number is
// checked so that a file with several records on one line is refused rather than misread.

namespace {

struct OffLayout {
  int vertex_extra = 0;       // values after x y z that the prefix requires (normal 3, texture coordinate 2)
  bool vertex_color = false;  // plus 1, 3 or 4 colour values
};

bool ColorCountOk(int64_t n) { return n == 1 || n == 3 || n == 4; }  // colour-map index, RGB, RGBA

}  // namespace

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

}  // namespace mesh_io_internal
}  // namespace meshae
