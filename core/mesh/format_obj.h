// Internal to core/mesh: called by mesh_io.cc behind the public API in core/mesh/mesh_io.h; nothing outside
// core/mesh includes it.
// The Wavefront OBJ format (vertices and faces only): a strict parser and a writer.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/mesh/format_common.h"
#include "core/mesh/tri_mesh.h"
#include "core/mesh/validation.h"

namespace meshae {
namespace mesh_io_internal {

// Vertices and polygons as listed; InvalidArgument naming the line and value, or ResourceExhausted past `limits`.
absl::StatusOr<PolygonSoup> ParseObj(absl::string_view text, const MeshLimits& limits);

// "v x y z" lines with `precision` significant digits, then 1-based "f i j k" lines.
std::string EncodeObj(const TriMesh& mesh, int precision);

}  // namespace mesh_io_internal
}  // namespace meshae
