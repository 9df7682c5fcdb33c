// Internal to core/mesh: called by mesh_io.cc behind the public API in core/mesh/mesh_io.h; nothing outside
// core/mesh includes it.
// The OFF format: a strict parser (format_off.cc describes the accepted layout) and a writer.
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
absl::StatusOr<PolygonSoup> ParseOff(absl::string_view text, const MeshLimits& limits);

// "OFF", the counts, then vertices with `precision` significant digits and triangles.
std::string EncodeOff(const TriMesh& mesh, int precision);

}  // namespace mesh_io_internal
}  // namespace meshae
