// Ground-truth correspondence of a Dataset (core/data/dataset.h) in the two forms the rest of meshae uses:
//   - a dense template -> shape map, the pull-back of docs/design.md section 2: for shape s with template t,
//     template_to_shape has length #V_t and template_to_shape[v] is the vertex of s that template vertex v
//     corresponds to (T_ts; C_st = Phi_t^T M_t Phi_s[T_ts, :]);
//   - sparse corresponding vertex lists between two shapes of a category, for geodesic scoring.
// Per ground-truth kind:
//   vts        row k of every .vts file is one body point. Template vertices listed in the template's file map
//              through their row (the first row that lists them); every other template vertex takes the row of
//              its nearest listed template vertex (DenseTemplateToShapeMap says why Euclidean nearest is used).
//              Pairs: row k of the source's file with row k of the target's.
//   identity   within a category: vertex v of one shape is vertex v of the other (equal vertex counts checked).
//   canonical  synthetic: each template vertex maps to the shape vertex nearest to it in rest-pose coordinates
//              (canonical/<name>.txt columns rx ry rz). Pairs: the .vts rows, like vts.
//   none       FailedPrecondition.
#pragma once

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/mesh/tri_mesh.h"

namespace meshae {

struct GroundTruthOptions {
  int64_t max_vts_bytes = int64_t{64} << 20;         // per .vts file (FAUST_r's are 25 KB)
  int64_t max_canonical_bytes = int64_t{1} << 30;    // per canonical/<name>.txt
  MeshReadOptions mesh;                              // for the overloads that read meshes themselves
};

struct TemplateToShapeMap {
  int template_shape = 0;              // dataset shape indices
  int shape = 0;
  std::vector<int> template_to_shape;  // length #V_template, values in [0, #V_shape)
};

// The dense map of `shape` from its category's template. `template_mesh` and `shape_mesh` are those two shapes'
// meshes (read by the caller, e.g. with LoadShapeMesh, so that nothing is read twice). FailedPrecondition when
// the dataset has no ground truth; NotFound naming a missing .vts or canonical file; InvalidArgument naming file
// and line for malformed content, an id beyond its mesh's vertex count, or files of different row counts.
absl::StatusOr<TemplateToShapeMap> DenseTemplateToShapeMap(const Dataset& dataset, int shape,
                                                           const TriMesh& template_mesh, const TriMesh& shape_mesh,
                                                           const GroundTruthOptions& options = {});
// The dense pull-back between any two shapes of one category: the result has length #V_from and result[v] is the
// vertex of `to` that vertex v of `from` corresponds to (for an edge i -> j of a map network, T_ji is
// DenseGroundTruthMap(from = j, to = i)). DenseTemplateToShapeMap is this with from = the template; unlisted
// vertices of `from` are extended from their nearest listed neighbour in the same way. InvalidArgument for shapes
// of different categories; otherwise the errors of DenseTemplateToShapeMap.
absl::StatusOr<std::vector<int>> DenseGroundTruthMap(const Dataset& dataset, int from, int to,
                                                     const TriMesh& from_mesh, const TriMesh& to_mesh,
                                                     const GroundTruthOptions& options = {});

// The same, reading the two meshes.
absl::StatusOr<TemplateToShapeMap> DenseTemplateToShapeMap(const Dataset& dataset, int shape,
                                                           const GroundTruthOptions& options = {});

// Corresponding vertices of two shapes of one category: source_vertices[k] on the source corresponds to
// target_vertices[k] on the target. InvalidArgument for shapes of different categories (no ground truth across
// categories), otherwise the errors of DenseTemplateToShapeMap.
struct CorrespondingVertices {
  std::vector<int> source_vertices;
  std::vector<int> target_vertices;
};
absl::StatusOr<CorrespondingVertices> GroundTruthPairs(const Dataset& dataset, int source, int target,
                                                       const TriMesh& source_mesh, const TriMesh& target_mesh,
                                                       const GroundTruthOptions& options = {});

// One .vts file as 0-based vertex ids: each non-blank line one id in `index_base` (0 or 1). When num_vertices
// >= 0, ids must be below it. InvalidArgument naming file and line for a non-integer, an id below the base or
// beyond the mesh; ResourceExhausted over max_bytes; NotFound for a missing file.
absl::StatusOr<std::vector<int>> ReadVtsRows(const std::string& path, int index_base, int64_t num_vertices,
                                             int64_t max_bytes);

// For every row of `points` (m by 3), the index of the nearest row of `candidates` (n by 3; n > 0) in Euclidean
// distance, ties to the lowest index. Brute force: exact, and cheap at FAUST_r sizes (5k x 5k; docs/benchmarks.md,
// "Figures recorded from earlier measurements").
std::vector<int> NearestRows(const VertexMatrix& points, const VertexMatrix& candidates);

}  // namespace meshae
