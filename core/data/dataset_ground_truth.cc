// Dense and sparse ground truth of a Dataset (core/data/dataset_ground_truth.h).
#include "core/data/dataset_ground_truth.h"

#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "core/common/file_util.h"
#include "core/common/status_macros.h"

namespace meshae {
namespace {

absl::Status CheckShape(const Dataset& dataset, int shape) {
  if (shape < 0 || shape >= static_cast<int>(dataset.shapes.size())) {
    return absl::OutOfRangeError(
        absl::StrCat("shape index ", shape, " outside [0, ", dataset.shapes.size(), ") of dataset ", dataset.root));
  }
  return absl::OkStatus();
}

absl::Status NoGroundTruth(const Dataset& dataset) {
  return absl::FailedPreconditionError(absl::StrCat(
      "dataset ", dataset.root, " (layout ", DatasetLayoutName(dataset.layout),
      ") has no ground-truth correspondence; describe it in meshae_dataset.json (\"ground_truth\") or use "
      "computed maps"));
}

absl::StatusOr<std::vector<int>> ShapeVts(const Dataset& dataset, int shape, int64_t num_vertices,
                                          const GroundTruthOptions& options) {
  const DatasetShape& s = dataset.shapes[shape];
  if (s.vts_path.empty()) {
    return absl::FailedPreconditionError(absl::StrCat("shape '", s.name, "' of ", dataset.root, " has no .vts file"));
  }
  return ReadVtsRows(s.vts_path, dataset.vts_index_base, num_vertices, options.max_vts_bytes);
}

// Row k of the two files is one point, so the files must have equally many rows.
absl::Status CheckSameRows(const Dataset& dataset, int a, const std::vector<int>& rows_a, int b,
                           const std::vector<int>& rows_b) {
  if (rows_a.size() == rows_b.size()) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(dataset.shapes[b].vts_path, " has ", rows_b.size(),
                                                 " rows but ", dataset.shapes[a].vts_path, " has ", rows_a.size(),
                                                 "; row k of every .vts file of a category must be the same point"));
}

absl::Status CheckSameVertexCount(const Dataset& dataset, int a, int64_t na, int b, int64_t nb) {
  if (na == nb) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(
      "identity ground truth needs equal vertex counts, but '", dataset.shapes[a].name, "' has ", na, " and '",
      dataset.shapes[b].name, "' has ", nb, " vertices"));
}

// canonical/<name>.txt: "ux uy uz rx ry rz" per vertex; returns the r columns (#V by 3).
absl::StatusOr<VertexMatrix> ReadRestPositions(const std::string& path, int64_t num_vertices, int64_t max_bytes) {
  MESHAE_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path, max_bytes));
  VertexMatrix rest(num_vertices, 3);
  int64_t row = 0;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    line = absl::StripAsciiWhitespace(line);
    if (line.empty()) continue;
    const std::vector<absl::string_view> fields = absl::StrSplit(line, ' ', absl::SkipEmpty());
    double values[6];
    bool ok = fields.size() == 6;
    for (size_t i = 0; ok && i < 6; ++i) ok = absl::SimpleAtod(fields[i], &values[i]) && std::isfinite(values[i]);
    if (!ok) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ":", line_number, ": expected six finite numbers 'ux uy uz rx ry rz'"));
    }
    if (row >= num_vertices) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ":", line_number, ": more rows than the mesh's ", num_vertices, " vertices"));
    }
    rest.row(row++) << values[3], values[4], values[5];
  }
  if (row != num_vertices) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, " has ", row, " rows but the mesh has ", num_vertices, " vertices"));
  }
  return rest;
}

absl::StatusOr<std::vector<int>> DenseFromVts(const Dataset& dataset, int from, int to,
                                              const TriMesh& from_mesh, const TriMesh& to_mesh,
                                              const GroundTruthOptions& options) {
  MESHAE_ASSIGN_OR_RETURN(const std::vector<int> from_rows,
                          ShapeVts(dataset, from, from_mesh.num_vertices(), options));
  MESHAE_ASSIGN_OR_RETURN(const std::vector<int> to_rows,
                          ShapeVts(dataset, to, to_mesh.num_vertices(), options));
  MESHAE_RETURN_IF_ERROR(CheckSameRows(dataset, from, from_rows, to, to_rows));
  if (from_rows.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(dataset.shapes[from].vts_path, " lists no vertex"));
  }

  // (Written for from = the template, the usual case; nothing below depends on it.)
  // row_of[v]: the first row listing template vertex v, or -1. Several rows can name one vertex (each row is the
  // vertex nearest to a point of the original template, and two points can share a nearest vertex); the first
  // keeps the choice deterministic, and any of them is a correct correspondence to within that spacing.
  const int64_t nt = from_mesh.num_vertices();
  std::vector<int> row_of(nt, -1);
  for (size_t k = 0; k < from_rows.size(); ++k) {
    if (row_of[from_rows[k]] < 0) row_of[from_rows[k]] = static_cast<int>(k);
  }

  // Unlisted template vertices take the row of the nearest listed template vertex, nearest in 3D on the template.
  // Why Euclidean is acceptable: the listed vertices cover the surface at about the mesh's own spacing (FAUST_r:
  // 5000 rows on ~5000 vertices), so the nearest listed vertex lies within an edge or two, where Euclidean and
  // geodesic distance agree. Failure mode: where two surface parts come closer than that spacing (fingers,
  // thighs, an arm touching the torso) the Euclidean nearest can lie on the other part, geodesically far away; a
  // multi-source Dijkstra over the template's edges would avoid it at the cost of a graph search.
  std::vector<int> listed, unlisted;
  for (int64_t v = 0; v < nt; ++v) (row_of[v] >= 0 ? listed : unlisted).push_back(static_cast<int>(v));
  VertexMatrix listed_points(static_cast<int64_t>(listed.size()), 3), unlisted_points(unlisted.size(), 3);
  for (size_t i = 0; i < listed.size(); ++i) listed_points.row(i) = from_mesh.V.row(listed[i]);
  for (size_t i = 0; i < unlisted.size(); ++i) unlisted_points.row(i) = from_mesh.V.row(unlisted[i]);
  const std::vector<int> nearest = NearestRows(unlisted_points, listed_points);
  for (size_t i = 0; i < unlisted.size(); ++i) row_of[unlisted[i]] = row_of[listed[nearest[i]]];

  std::vector<int> from_to_to(nt);
  for (int64_t v = 0; v < nt; ++v) from_to_to[v] = to_rows[row_of[v]];
  return from_to_to;
}

absl::StatusOr<std::vector<int>> DenseFromCanonical(const Dataset& dataset, int from, int to,
                                                    const TriMesh& from_mesh, const TriMesh& to_mesh,
                                                    const GroundTruthOptions& options) {
  MESHAE_ASSIGN_OR_RETURN(const VertexMatrix from_rest,
                          ReadRestPositions(dataset.shapes[from].canonical_path,
                                            from_mesh.num_vertices(), options.max_canonical_bytes));
  MESHAE_ASSIGN_OR_RETURN(const VertexMatrix to_rest,
                          ReadRestPositions(dataset.shapes[to].canonical_path, to_mesh.num_vertices(),
                                            options.max_canonical_bytes));
  return NearestRows(from_rest, to_rest);
}

}  // namespace

std::vector<int> NearestRows(const VertexMatrix& points, const VertexMatrix& candidates) {
  // Coordinates as three separate arrays so that the inner loop runs over contiguous doubles.
  const Eigen::VectorXd cx = candidates.col(0), cy = candidates.col(1), cz = candidates.col(2);
  const int64_t n = candidates.rows();
  std::vector<int> nearest(points.rows(), 0);
  for (int64_t i = 0; i < points.rows(); ++i) {
    const double px = points(i, 0), py = points(i, 1), pz = points(i, 2);
    double best = std::numeric_limits<double>::infinity();
    int64_t best_j = 0;
    for (int64_t j = 0; j < n; ++j) {
      const double dx = cx[j] - px, dy = cy[j] - py, dz = cz[j] - pz;
      const double d = dx * dx + dy * dy + dz * dz;
      if (d < best) {
        best = d;
        best_j = j;
      }
    }
    nearest[i] = static_cast<int>(best_j);
  }
  return nearest;
}

absl::StatusOr<std::vector<int>> ReadVtsRows(const std::string& path, int index_base, int64_t num_vertices,
                                             int64_t max_bytes) {
  MESHAE_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path, max_bytes));
  std::vector<int> rows;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    line = absl::StripAsciiWhitespace(line);
    if (line.empty()) continue;
    int64_t id = 0;
    if (!absl::SimpleAtoi(line, &id)) {
      return absl::InvalidArgumentError(absl::StrCat(path, ":", line_number, ": expected a vertex id, got '",
                                                     line.substr(0, 40), "'"));
    }
    if (id < index_base) {
      return absl::InvalidArgumentError(absl::StrCat(path, ":", line_number, ": vertex id ", id, " is below ",
                                                     index_base, " (ids are ", index_base, "-based)"));
    }
    const int64_t vertex = id - index_base;
    if (vertex > std::numeric_limits<int>::max() || (num_vertices >= 0 && vertex >= num_vertices)) {
      return absl::InvalidArgumentError(absl::StrCat(path, ":", line_number, ": vertex id ", id,
                                                     " is beyond the mesh's ", num_vertices, " vertices"));
    }
    rows.push_back(static_cast<int>(vertex));
  }
  return rows;
}

absl::StatusOr<std::vector<int>> DenseGroundTruthMap(const Dataset& dataset, int from, int to,
                                                     const TriMesh& from_mesh, const TriMesh& to_mesh,
                                                     const GroundTruthOptions& options) {
  MESHAE_RETURN_IF_ERROR(CheckShape(dataset, from));
  MESHAE_RETURN_IF_ERROR(CheckShape(dataset, to));
  if (dataset.ground_truth == GroundTruthKind::kNone) return NoGroundTruth(dataset);
  if (dataset.shapes[from].category != dataset.shapes[to].category) {
    return absl::InvalidArgumentError(absl::StrCat("no ground truth across categories: '", dataset.shapes[from].name,
                                                   "' is ", dataset.shapes[from].category, ", '",
                                                   dataset.shapes[to].name, "' is ", dataset.shapes[to].category));
  }
  // A shape's map to itself is exactly the identity. The vts extension below would instead send an unlisted
  // vertex to its nearest listed neighbour, right for other shapes but a needless error on the shape itself.
  const bool identity = from == to || dataset.ground_truth == GroundTruthKind::kIdentity;
  if (identity) {
    MESHAE_RETURN_IF_ERROR(CheckSameVertexCount(dataset, from, from_mesh.num_vertices(), to, to_mesh.num_vertices()));
    std::vector<int> map(from_mesh.num_vertices());
    std::iota(map.begin(), map.end(), 0);
    return map;
  }
  switch (dataset.ground_truth) {
    case GroundTruthKind::kVtsRows:
      return DenseFromVts(dataset, from, to, from_mesh, to_mesh, options);
    case GroundTruthKind::kCanonical:
      return DenseFromCanonical(dataset, from, to, from_mesh, to_mesh, options);
    case GroundTruthKind::kNone:
    case GroundTruthKind::kIdentity:
      break;
  }
  return absl::InternalError("unknown ground-truth kind");
}

absl::StatusOr<TemplateToShapeMap> DenseTemplateToShapeMap(const Dataset& dataset, int shape,
                                                           const TriMesh& template_mesh, const TriMesh& shape_mesh,
                                                           const GroundTruthOptions& options) {
  MESHAE_RETURN_IF_ERROR(CheckShape(dataset, shape));
  TemplateToShapeMap map;
  map.template_shape = dataset.TemplateOf(shape);
  map.shape = shape;
  MESHAE_ASSIGN_OR_RETURN(map.template_to_shape,
                          DenseGroundTruthMap(dataset, map.template_shape, shape, template_mesh, shape_mesh, options));
  return map;
}

absl::StatusOr<TemplateToShapeMap> DenseTemplateToShapeMap(const Dataset& dataset, int shape,
                                                           const GroundTruthOptions& options) {
  MESHAE_RETURN_IF_ERROR(CheckShape(dataset, shape));
  if (dataset.ground_truth == GroundTruthKind::kNone) return NoGroundTruth(dataset);
  const int template_shape = dataset.TemplateOf(shape);
  MESHAE_ASSIGN_OR_RETURN(const TriMesh template_mesh, LoadShapeMesh(dataset, template_shape, options.mesh));
  if (template_shape == shape) return DenseTemplateToShapeMap(dataset, shape, template_mesh, template_mesh, options);
  MESHAE_ASSIGN_OR_RETURN(const TriMesh shape_mesh, LoadShapeMesh(dataset, shape, options.mesh));
  return DenseTemplateToShapeMap(dataset, shape, template_mesh, shape_mesh, options);
}

absl::StatusOr<CorrespondingVertices> GroundTruthPairs(const Dataset& dataset, int source, int target,
                                                       const TriMesh& source_mesh, const TriMesh& target_mesh,
                                                       const GroundTruthOptions& options) {
  MESHAE_RETURN_IF_ERROR(CheckShape(dataset, source));
  MESHAE_RETURN_IF_ERROR(CheckShape(dataset, target));
  if (dataset.ground_truth == GroundTruthKind::kNone) return NoGroundTruth(dataset);
  if (dataset.shapes[source].category != dataset.shapes[target].category) {
    return absl::InvalidArgumentError(absl::StrCat("no ground truth across categories: '",
                                                   dataset.shapes[source].name, "' is ",
                                                   dataset.shapes[source].category, ", '",
                                                   dataset.shapes[target].name, "' is ",
                                                   dataset.shapes[target].category));
  }
  CorrespondingVertices pairs;
  if (dataset.ground_truth == GroundTruthKind::kIdentity) {
    MESHAE_RETURN_IF_ERROR(CheckSameVertexCount(dataset, source, source_mesh.num_vertices(), target,
                                                target_mesh.num_vertices()));
    pairs.source_vertices.resize(source_mesh.num_vertices());
    std::iota(pairs.source_vertices.begin(), pairs.source_vertices.end(), 0);
    pairs.target_vertices = pairs.source_vertices;
    return pairs;
  }
  // vts and canonical: the .vts rows (canonical data is dense, but scoring on FAUST-style sparse rows keeps the
  // metric the same across datasets).
  MESHAE_ASSIGN_OR_RETURN(pairs.source_vertices, ShapeVts(dataset, source, source_mesh.num_vertices(), options));
  MESHAE_ASSIGN_OR_RETURN(pairs.target_vertices, ShapeVts(dataset, target, target_mesh.num_vertices(), options));
  MESHAE_RETURN_IF_ERROR(CheckSameRows(dataset, source, pairs.source_vertices, target, pairs.target_vertices));
  return pairs;
}

}  // namespace meshae
