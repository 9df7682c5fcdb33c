// Internal to core/mesh: called by mesh_io.cc behind the public API in core/mesh/mesh_io.h; nothing outside
// core/mesh includes it.
// The PLY format, ascii and binary (either byte order): a strict parser and a writer.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/mesh/format_common.h"
#include "core/mesh/tri_mesh.h"
#include "core/mesh/validation.h"

namespace meshae {
namespace mesh_io_internal {

// The 'vertex' element's x, y, z and the 'face' element's vertex_indices; other elements and properties are read
// and skipped. InvalidArgument naming the line (or byte) and value, or ResourceExhausted past `limits`.
absl::StatusOr<PolygonSoup> ParsePly(absl::string_view bytes, const MeshLimits& limits);

// Double coordinates, ascii with `precision` significant digits or binary little-endian.
std::string EncodePly(const TriMesh& mesh, bool binary, int precision);

}  // namespace mesh_io_internal
}  // namespace meshae
