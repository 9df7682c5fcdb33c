// Geodesic distances on triangle meshes and the geodesic error of point-to-point maps (docs/design.md section 3,
// last bullet).
//
// HeatGeodesicSolver is the heat method (Crane, Weischedel, Wardetzky 2013): with L the PSD cotan stiffness and M
// the lumped mass of laplacian.h,
//   1. heat:     (M + t L) u = delta_sources, t = time_factor * h^2 (h the mean edge length);
//   2. field:    per face X = -grad u / |grad u| (unit vectors pointing away from the sources);
//   3. Poisson:  L phi = -div X (div the integrated divergence at vertices; L = -Laplacian, hence the sign),
// and phi shifted so that it is 0 at the sources. The matrices are factored once in the constructor (CHOLMOD via
// SparseLdlt), so one distance field costs two back-substitutions plus O(#F) work; DistancesFromEach runs many
// sources through the factors together (Eigen's SimplicialLDLT factors as fast but solves one column at a time,
// several times slower per column than SparseLdlt's blocked solves on 5k vertices: docs/benchmarks.md, "Figures
// recorded from earlier measurements"). By default only the Neumann heat solution is used;
// HeatGeodesicOptions::average_boundary_conditions adds the paper's average with the Dirichlet one.
//
// DijkstraGeodesics gives exact shortest paths along mesh edges: an upper bound of the true geodesic, too long on
// average and more so in the worst directions of a mesh (the zig-zag of edge paths; measured on an icosphere:
// docs/results.md, "Figures recorded from earlier measurements"); the Python reference scorer uses it, so scores
// computed with it are directly comparable.
//
// Vertices in connected components (through faces) that contain no source get +infinity from both methods.
#pragma once

#include <memory>
#include <string>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "core/mesh/tri_mesh.h"

namespace meshae {

struct HeatGeodesicOptions {
  // t = time_factor * (mean edge length)^2. 1 is the paper's choice: smaller values are more accurate on good
  // meshes but amplify noise from poorly shaped triangles; larger ones smooth the distance (and round its cone at
  // the source).
  double time_factor = 1.0;
  // On meshes with boundary, heat with the average of the Neumann solution and the Dirichlet one (u = 0 on the
  // boundary), as the paper suggests: the Neumann solution alone bends distances towards the boundary, the
  // Dirichlet one away from it. Costs a third factorisation and a third solve per field. Sources on the boundary
  // get no heat from the Dirichlet half (only the direction of grad u matters, so a lone one is unaffected).
  bool average_boundary_conditions = false;
  // Threads for the triangular solves and the per-face fields of DistancesFromEach (columns are split between
  // them). 1 by default: on the 2-core development machine 2 threads scored 5000 points no faster, other jobs
  // running (docs/benchmarks.md, "Figures recorded from earlier measurements"); worth raising on a dedicated
  // multi-core host.
  int threads = 1;
};

class HeatGeodesicSolver {
 public:
  // Builds and factors the heat and Poisson systems. InvalidArgument for an empty mesh, out-of-range face indices,
  // non-finite coordinates or a non-positive time factor; Internal if a factorisation fails.
  static absl::StatusOr<std::unique_ptr<HeatGeodesicSolver>> Create(const TriMesh& mesh,
                                                                    const HeatGeodesicOptions& options = {});
  ~HeatGeodesicSolver();
  HeatGeodesicSolver(const HeatGeodesicSolver&) = delete;
  HeatGeodesicSolver& operator=(const HeatGeodesicSolver&) = delete;

  // Distance (#V) to the nearest of the source vertices. The free constant of each component is fixed by making
  // the mean over its sources 0; then negative values (a hair, next to the sources) are clamped to 0 and the
  // sources set to exactly 0. +infinity on components without a source. InvalidArgument for no sources or an
  // index outside [0, #V).
  absl::StatusOr<Eigen::VectorXd> Distances(absl::Span<const int> sources) const;

  // One distance field per source: column k (#V by sources.size()) is the distance from sources[k] alone.
  // Cheaper per source than calls to Distances because each pass over the factors serves several columns.
  absl::StatusOr<Eigen::MatrixXd> DistancesFromEach(absl::Span<const int> sources) const;

  double time_step() const;
  int64_t num_vertices() const;

 private:
  struct Impl;
  explicit HeatGeodesicSolver(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Free-function shortcut: factors, solves once. Prefer the class when several distance fields are needed.
absl::StatusOr<Eigen::VectorXd> HeatGeodesics(const TriMesh& mesh, absl::Span<const int> sources,
                                              const HeatGeodesicOptions& options = {});

// Shortest paths along mesh edges (edge lengths as weights) to the nearest source. Same conventions and errors as
// HeatGeodesicSolver::Distances.
absl::StatusOr<Eigen::VectorXd> DijkstraGeodesics(const TriMesh& mesh, absl::Span<const int> sources);

enum class GeodesicMethod { kHeat, kDijkstra };

struct GeodesicErrorOptions {
  GeodesicMethod method = GeodesicMethod::kHeat;
  HeatGeodesicOptions heat;
};

struct GeodesicError {
  Eigen::VectorXd distances;  // per point: geodesic distance on the target between predicted and true vertex
  double normalization = 0;   // sqrt(total area of the target)
  // 100 * distance / normalization, averaged over the points (mean) or its median. +infinity when a predicted
  // vertex lies on another connected component than its true vertex.
  double mean = 0;
  double median = 0;
  std::string method;  // "heat" or "dijkstra"
};

// Scores a point-to-point map against ground truth on the target mesh: point k was mapped to target vertex
// predicted[k] and should have been mapped to true_vertices[k]. One distance field is solved per distinct true
// vertex. InvalidArgument for an invalid mesh, lists of different lengths, no points, or an index out of range.
absl::StatusOr<GeodesicError> ComputeGeodesicError(const TriMesh& target, absl::Span<const int> predicted,
                                                   absl::Span<const int> true_vertices,
                                                   const GeodesicErrorOptions& options = {});

}  // namespace meshae
