// Matching two meshes with no model (docs/design.md section 3): WKS descriptors -> functional map -> ZoomOut.
// Plain WKS is intrinsic, so it cannot tell a shape from its mirror image: on humans it confuses left and right.
// An orientation-aware term (orientation_weight > 0) resolves that; see the implementation for the method and
// docs/benchmarks.md, "Matching", for its measured effect.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/fmap/functional_map.h"
#include "core/fmap/zoomout.h"
#include "core/mesh/tri_mesh.h"
#include "core/spectral/descriptors.h"
#include "core/spectral/mesh_operators.h"

namespace meshae {

struct AxiomaticMatchOptions {
  int k_descriptor_fit = 30;   // size of the initial functional map (ZoomOut's k_start)
  WksOptions wks;
  FunctionalMapSolveOptions solve;
  double orientation_weight = 0;  // 0: plain WKS fit; > 0: with the orientation-aware term
  // Descriptors (evenly spaced WKS columns) that get an orientation operator each (core/fmap/orientation.h).
  // The weight is relative: the term's weight is orientation_weight * ||A||^2 / (mean over the two shapes of
  // sum_i ||O_i||^2), A the source descriptor coefficients, so it does not depend on descriptor or mesh scale.
  int orientation_descriptors = 25;
  ZoomOutOptions zoomout;         // k_start is overridden by k_descriptor_fit
  int zoomout_samples = 0;        // > 0: sampled ZoomOut with this many farthest points per shape (at most
                                  // all of a shape's vertices); 0: exact
  // More orientation weights to fit besides orientation_weight (when that is > 0): every weight gives a
  // candidate fit, each candidate is scored (MatchQuality::selection_score of the p2p map it induces at
  // k_descriptor_fit) and only the best is refined by ZoomOut. Different weights fail on different pairs (a
  // small weight lets a strong descriptor mismatch win, a large one outweighs the descriptors), so the
  // choice among a few costs one extra fit each instead of extra ZoomOut runs (docs/benchmarks.md, "Matching").
  std::vector<double> extra_orientation_weights;
  // Consulted between the fits and by every ZoomOut iteration (zoomout.cancel is replaced by this one).
  CancelCheck cancel;
};

// How well a point map agrees with the two shapes' descriptors and orientations, measured on the functional
// map C (k_descriptor_fit square) it induces: lower is better, 0 for a map that preserves both exactly.
struct MatchQuality {
  double descriptor_residual = 0;   // ||C A - B||^2 / ||B||^2 (A, B: WKS coefficients)
  double orientation_residual = 0;  // sum_i ||C O_i^s - O_i^t C||^2 / sum_i (||C O_i^s||^2 + ||O_i^t C||^2):
                                    // ~0 orientation-preserving, ~2 for a mirror image; 0 when not computed
  double orthogonality_error = 0;   // ||C^T C - I||_F / sqrt(k): a near-isometry has C near orthogonal
  double selection_score() const { return descriptor_residual + orientation_residual; }
};

struct AxiomaticMatchTimings {
  double fmap = 0;     // descriptors + functional-map fit
  double zoomout = 0;  // refinement + final p2p
};

struct AxiomaticMatch {
  std::vector<int> target_to_source;   // #V_target: the source vertex of each target vertex
  Eigen::MatrixXd C_source_to_target;  // k_end by k_end
  Eigen::MatrixXd C_initial_source_to_target;  // the descriptor fit, k_descriptor_fit square
  double chosen_orientation_weight = 0;        // the candidate weight that won (orientation_weight if only one)
  std::vector<double> candidate_scores;        // selection_score of each candidate, in the order tried
  // Of the final map, at k_descriptor_fit: the service's match quality score.
  MatchQuality quality;
  AxiomaticMatchTimings seconds;
};

// Orientation-aware fit (orientation_weight > 0): Ren et al. 2018's orientation-preserving operators
// O_i = Phi^+ <n x grad f_i, grad .> Phi for WKS columns f_i on each shape, and
//   ||C A - B||^2 + mu Laplacian term + w sum_i ||C O_i^source - O_i^target C||^2
// solved jointly for all entries of C (SolveFunctionalMapWithOperators). A mirror image flips the sign of
// O_i, which is what lets the fit tell a shape from its reflection. The per-face normals come from the meshes'
// counter-clockwise winding (outward for the FAUST and synthetic meshes), not from the operators' frames.
// The recommended orientation_weight, measured on FAUST_r (docs/benchmarks.md, "Matching"): from 0.02 to 0.1 the
// term fixes the left-right flips of plain WKS; at 0.2 and above it starts to outweigh the descriptors and
// makes its own mistakes.
inline constexpr double kRecommendedOrientationWeight = 0.05;

// The matching meshae uses wherever the caller does not choose (meshae-lab, the server, basis building): the
// orientation-aware fit at kRecommendedOrientationWeight, 0.5 and 2 (scored, the best refined; on the 300 FAUST_r
// test pairs this clearly lowers the mean error against 0.05 alone: docs/benchmarks.md, "Matching") and ZoomOut on
// 500 farthest-point samples per shape (exact ZoomOut costs far more for a small gain: docs/benchmarks.md,
// "Matching" and "Figures recorded from earlier measurements").
AxiomaticMatchOptions RecommendedAxiomaticMatchOptions();

// The operators MatchAxiomatic needs under `options`: enough eigenpairs for ZoomOut's end (at least the
// pipeline's usual 128, so that the eigensolve is the one the rest of meshae caches), and tangent frames only
// when the orientation term uses them (the gradients cost as much again as the Laplacian).
MeshOperatorOptions MatchingOperatorOptions(const AxiomaticMatchOptions& options, int threads = 1);

// What matching needs of one shape that does not depend on the other: its WKS coefficients, orientation operators
// and ZoomOut samples. A server prepares each template's side once per model version instead of once per request
// (a noticeable part of a 5k-vertex match: docs/benchmarks.md, "Figures recorded from earlier measurements"). A
// side is valid only under the options it was prepared with (checked).
struct MatchSide {
  AxiomaticMatchOptions options;
  int64_t num_vertices = 0;
  Eigen::MatrixXd coefficients;                        // k_descriptor_fit by #WKS columns: Phi^+ WKS
  std::vector<Eigen::MatrixXd> orientation_operators;  // empty without the orientation term
  std::vector<int> samples;                            // ZoomOut samples; empty for exact ZoomOut
};
absl::StatusOr<MatchSide> PrepareMatchSide(const TriMesh& mesh, const MeshOperators& ops,
                                           const AxiomaticMatchOptions& options);

// Both meshes area-normalised, with operators of at least zoomout.k_end eigenpairs (frames/normals are needed
// when orientation_weight > 0). InvalidArgument naming the problem for inconsistent inputs.
absl::StatusOr<AxiomaticMatch> MatchAxiomatic(const TriMesh& source, const MeshOperators& source_ops,
                                              const TriMesh& target, const MeshOperators& target_ops,
                                              const AxiomaticMatchOptions& options = {});
// The same with the source's side prepared beforehand (PrepareMatchSide with the same options and operators):
// identical results. InvalidArgument for a side prepared under other options or for another mesh.
absl::StatusOr<AxiomaticMatch> MatchAxiomatic(const MatchSide& source_side, const MeshOperators& source_ops,
                                              const TriMesh& target, const MeshOperators& target_ops,
                                              const AxiomaticMatchOptions& options);

}  // namespace meshae
