// Internal to core/mesh: called by mesh_io.cc behind the public API in core/mesh/mesh_io.h; nothing outside
// core/mesh includes it.
// The STL format, ascii and binary: a strict parser that merges equal corners into shared vertices
// (format_stl.cc says when) and a writer.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/mesh/format_common.h"
#include "core/mesh/tri_mesh.h"
#include "core/mesh/validation.h"

namespace meshae {
namespace mesh_io_internal {

// Binary or ascii, told apart by the file's size and first keyword. InvalidArgument naming the line and value, or
// ResourceExhausted past `limits`.
absl::StatusOr<PolygonSoup> ParseStl(absl::string_view bytes, const MeshLimits& limits);

// Ascii with `precision` significant digits, or binary (float32; InvalidArgument for a coordinate beyond its range).
absl::StatusOr<std::string> EncodeStl(const TriMesh& mesh, bool binary, int precision);

}  // namespace mesh_io_internal
}  // namespace meshae
