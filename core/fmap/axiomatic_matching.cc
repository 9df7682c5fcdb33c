// Measured (tests/core/fmap/axiomatic_matching_test.cc DISABLED_FaustOrientation): FAUST_r, the first 20 pairs of
// test_pairs.txt, NormalizeArea, ComputeMeshOperators k_eig 128, defaults otherwise (WKS 100 energies, fit at
// k = 30, mu 1e-3 plain mask, 25 orientation descriptors), ZoomOut 30 -> 120 step 3 on 500 + 500 FPS samples.
// Error: Dijkstra geodesic distance on the source mesh between the predicted and the true source vertex over the
// 5000 .vts pairs, x100 / sqrt(source area). "Flips": pairs above 10, i.e. left and right swapped.
//     orientation_weight   mean   median   flips   fit + ZoomOut per pair (2-core Xeon, shared)
//     0 (plain WKS)        8.20    3.00     3      0.9 s
//     0.005                3.56    2.60     1
//     0.01                 2.88    2.63     0
//     0.02                 2.60    2.53     0
//     0.05 (recommended)   2.59    2.52     0      1.0-1.4 s (the joint 900-unknown solve: ~0.3 s of it)
//     0.1                  2.78    2.55     1
//     0.2                  3.60    2.54     1
//     0.3                  3.85    2.57     1
//     1                    4.38    2.53     2
//     3                    3.99    2.51     2
//     10                   4.20    2.54     3
// The weight was chosen on these same pairs. Held out, pairs 21-40 (MESHAE_FAUST_SKIP=20): plain 12.78 mean /
// 3.20 median with 7 flips, weight 0.05 4.11 / 2.15 with 2 flips. Too large a weight hurts
// because the operators commute with the wrong map too (tr_reg_002 -> tr_reg_003 gets 32 at weight 1): they are
// built from WKS columns, which are only approximately preserved by the true map.
#include "core/fmap/axiomatic_matching.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/common/timer.h"
#include "core/fmap/orientation.h"
#include "core/fmap/sampling.h"

namespace meshae {
namespace {

absl::Status CheckInputs(const TriMesh& mesh, const MeshOperators& ops, const AxiomaticMatchOptions& options,
                         const char* which) {
  if (mesh.empty()) return absl::InvalidArgumentError(absl::StrCat("MatchAxiomatic: the ", which, " mesh is empty"));
  if (ops.num_vertices() != mesh.num_vertices() || ops.evecs.rows() != mesh.num_vertices() ||
      ops.evecs.cols() != ops.k()) {
    return absl::InvalidArgumentError(absl::StrCat("MatchAxiomatic: the ", which, " operators (", ops.num_vertices(),
                                                   " vertices, evecs ", ops.evecs.rows(), " by ", ops.evecs.cols(),
                                                   ", ", ops.k(), " eigenvalues) do not describe the ", which,
                                                   " mesh (", mesh.num_vertices(), " vertices)"));
  }
  const int k_needed = std::max(options.k_descriptor_fit, options.zoomout.k_end);
  if (ops.k() < k_needed) {
    return absl::InvalidArgumentError(absl::StrCat("MatchAxiomatic: the ", which, " operators have ", ops.k(),
                                                   " eigenpairs, need ", k_needed,
                                                   " (max of k_descriptor_fit and zoomout.k_end)"));
  }
  if (options.zoomout_samples > mesh.num_vertices()) {
    return absl::InvalidArgumentError(absl::StrCat("MatchAxiomatic: zoomout_samples = ", options.zoomout_samples,
                                                   " exceeds the ", which, " mesh's ", mesh.num_vertices(),
                                                   " vertices"));
  }
  return absl::OkStatus();
}

// Evenly spaced column ids: the WKS energies are log-spaced, so this spreads the operators over the spectrum.
std::vector<int> SpreadColumns(int available, int wanted) {
  const int count = std::min(available, wanted);
  std::vector<int> cols(count);
  for (int i = 0; i < count; ++i) {
    cols[i] = count == 1 ? available / 2 : static_cast<int>(static_cast<int64_t>(i) * (available - 1) / (count - 1));
  }
  return cols;
}

// The descriptor fit with the orientation term (see the header).
absl::StatusOr<Eigen::MatrixXd> OrientedDescriptorFit(const TriMesh& source, const MeshOperators& source_ops,
                                                      const Eigen::MatrixXd& source_wks, const TriMesh& target,
                                                      const MeshOperators& target_ops,
                                                      const Eigen::MatrixXd& target_wks,
                                                      const AxiomaticMatchOptions& options) {
  const int k = options.k_descriptor_fit;
  if (options.orientation_descriptors < 1) {
    return absl::InvalidArgumentError(absl::StrCat("MatchAxiomatic: orientation_descriptors must be >= 1, got ",
                                                   options.orientation_descriptors));
  }
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd A, ProjectOntoBasis(source_ops.evecs, source_ops.mass, source_wks, k));
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd B, ProjectOntoBasis(target_ops.evecs, target_ops.mass, target_wks, k));
  const std::vector<int> cols = SpreadColumns(static_cast<int>(source_wks.cols()), options.orientation_descriptors);
  OperatorCommutativityTerm term;
  MESHAE_ASSIGN_OR_RETURN(term.source_operators,
                          OrientationOperators(source, source_ops.evecs.leftCols(k), source_wks(Eigen::all, cols)));
  MESHAE_ASSIGN_OR_RETURN(term.target_operators,
                          OrientationOperators(target, target_ops.evecs.leftCols(k), target_wks(Eigen::all, cols)));
  // Scale-free weight: relative to the descriptor term's size, so that neither the number nor the magnitude of
  // the descriptors (nor the mesh scale, which the gradients carry) changes what a given weight means.
  double operator_norm = 0;
  for (size_t i = 0; i < cols.size(); ++i) {
    operator_norm += 0.5 * (term.source_operators[i].squaredNorm() + term.target_operators[i].squaredNorm());
  }
  if (!(operator_norm > 0) || !std::isfinite(operator_norm)) {
    // Constant descriptors have no gradient, so there is no orientation information to add.
    return SolveFunctionalMap(A, B, source_ops.evals.head(k), target_ops.evals.head(k), options.solve);
  }
  term.weight = options.orientation_weight * A.squaredNorm() / operator_norm;
  return SolveFunctionalMapWithOperators(A, B, source_ops.evals.head(k), target_ops.evals.head(k), term,
                                         options.solve);
}

}  // namespace

absl::StatusOr<AxiomaticMatch> MatchAxiomatic(const TriMesh& source, const MeshOperators& source_ops,
                                              const TriMesh& target, const MeshOperators& target_ops,
                                              const AxiomaticMatchOptions& options) {
  if (options.k_descriptor_fit < 1 || options.zoomout.k_end < options.k_descriptor_fit) {
    return absl::InvalidArgumentError(absl::StrCat("MatchAxiomatic: need 1 <= k_descriptor_fit <= zoomout.k_end, got ",
                                                   options.k_descriptor_fit, " and ", options.zoomout.k_end));
  }
  if (!(options.orientation_weight >= 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("MatchAxiomatic: orientation_weight must be >= 0, got ", options.orientation_weight));
  }
  if (options.zoomout_samples < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("MatchAxiomatic: zoomout_samples must be >= 0, got ", options.zoomout_samples));
  }
  MESHAE_RETURN_IF_ERROR(CheckInputs(source, source_ops, options, "source"));
  MESHAE_RETURN_IF_ERROR(CheckInputs(target, target_ops, options, "target"));

  AxiomaticMatch match;
  Stopwatch watch;
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd source_wks,
                          WaveKernelSignature(source_ops.evals, source_ops.evecs, source_ops.mass, options.wks));
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd target_wks,
                          WaveKernelSignature(target_ops.evals, target_ops.evecs, target_ops.mass, options.wks));
  const int k = options.k_descriptor_fit;
  if (options.orientation_weight == 0) {
    MESHAE_ASSIGN_OR_RETURN(match.C_initial_source_to_target,
                            FunctionalMapFromDescriptors(source_ops, source_wks, target_ops, target_wks, k, k,
                                                         options.solve));
  } else {
    MESHAE_ASSIGN_OR_RETURN(match.C_initial_source_to_target,
                            OrientedDescriptorFit(source, source_ops, source_wks, target, target_ops, target_wks,
                                                  options));
  }
  match.seconds.fmap = watch.Lap();

  ZoomOutOptions zoomout = options.zoomout;
  zoomout.k_start = k;
  ZoomOutSamples samples;
  if (options.zoomout_samples > 0) {
    MESHAE_ASSIGN_OR_RETURN(samples.source, FarthestPointSampling(source.V, options.zoomout_samples));
    MESHAE_ASSIGN_OR_RETURN(samples.target, FarthestPointSampling(target.V, options.zoomout_samples));
  }
  MESHAE_ASSIGN_OR_RETURN(ZoomOutResult refined,
                          ZoomOut(match.C_initial_source_to_target, source_ops.evecs, target_ops.evecs,
                                  target_ops.mass, zoomout, samples));
  match.target_to_source = std::move(refined.target_to_source);
  match.C_source_to_target = std::move(refined.C_source_to_target);
  match.seconds.zoomout = watch.Lap();
  return match;
}

}  // namespace meshae
