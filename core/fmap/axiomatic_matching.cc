// How the orientation weight was chosen (tests/core/fmap/axiomatic_matching_test.cc DISABLED_FaustOrientation):
// FAUST_r, the first 20 pairs of test_pairs.txt, NormalizeArea, ComputeMeshOperators k_eig 128, defaults otherwise
// (WKS 100 energies, fit at k = 30, mu 1e-3 plain mask, 25 orientation descriptors), ZoomOut 30 -> 120 step 3 on
// 500 + 500 FPS samples; error: Dijkstra geodesic distance on the source mesh between the predicted and the true
// source vertex over the .vts pairs, x100 / sqrt(source area), and "flips": pairs above 10, i.e. left and right
// swapped. Weights from 0 to 10 were tried; the mean, median and flips of each, and the time per pair, are in
// docs/benchmarks.md, "Matching". Small weights already remove most of plain WKS's flips, and the recommended one
// also holds on the held-out pairs 21-40 (MESHAE_FAUST_SKIP=20). Too large a weight hurts because the operators
// commute with the wrong map too (at weight 1 one pair scores far above the flip threshold): they are built from
// WKS columns, which are only approximately preserved by the true map.
#include "core/fmap/axiomatic_matching.h"

#include <algorithm>
#include <limits>
#include <cmath>
#include <utility>

#include <Eigen/QR>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/common/timer.h"
#include "core/fmap/map_conversion.h"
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

// What the descriptor fits share: the two sides' WKS coefficients and, when the orientation term is used, their
// operators.
struct FitProblem {
  const Eigen::MatrixXd& A;      // k by d, source WKS coefficients
  const Eigen::MatrixXd& B;      // k by d, target
  OperatorCommutativityTerm term;  // weight 0; operators empty when no orientation term is used
  double operator_norm = 0;      // mean over the two shapes of sum_i ||O_i||^2
};

FitProblem MakeFitProblem(const MatchSide& source, const MatchSide& target) {
  FitProblem problem{source.coefficients, target.coefficients, {}, 0};
  if (source.orientation_operators.empty() || target.orientation_operators.empty()) return problem;
  for (size_t i = 0; i < source.orientation_operators.size(); ++i) {
    problem.operator_norm +=
        0.5 * (source.orientation_operators[i].squaredNorm() + target.orientation_operators[i].squaredNorm());
  }
  if (!(problem.operator_norm > 0) || !std::isfinite(problem.operator_norm)) {
    // Constant descriptors have no gradient, so there is no orientation information to add.
    problem.operator_norm = 0;
    return problem;
  }
  problem.term.source_operators = source.orientation_operators;
  problem.term.target_operators = target.orientation_operators;
  return problem;
}

// The descriptor fit at one orientation weight (0 or no operators: the plain per-row solve).
absl::StatusOr<Eigen::MatrixXd> FitAtWeight(const FitProblem& problem, const MeshOperators& source_ops,
                                            const MeshOperators& target_ops, double weight,
                                            const AxiomaticMatchOptions& options) {
  const int k = options.k_descriptor_fit;
  if (weight == 0 || problem.term.source_operators.empty()) {
    return SolveFunctionalMap(problem.A, problem.B, source_ops.evals.head(k), target_ops.evals.head(k),
                              options.solve);
  }
  OperatorCommutativityTerm term = problem.term;
  // Scale-free weight: relative to the descriptor term's size, so that neither the number nor the magnitude of
  // the descriptors (nor the mesh scale, which the gradients carry) changes what a given weight means.
  term.weight = weight * problem.A.squaredNorm() / problem.operator_norm;
  return SolveFunctionalMapWithOperators(problem.A, problem.B, source_ops.evals.head(k), target_ops.evals.head(k),
                                         term, options.solve);
}

// MatchQuality of the functional map C (k square) induced by a point map.
MatchQuality Quality(const Eigen::MatrixXd& C, const FitProblem& problem) {
  MatchQuality q;
  const double b = problem.B.squaredNorm();
  q.descriptor_residual = b > 0 ? (C * problem.A - problem.B).squaredNorm() / b : 0;
  double residual = 0, scale = 0;
  for (size_t i = 0; i < problem.term.source_operators.size(); ++i) {
    const Eigen::MatrixXd left = C * problem.term.source_operators[i];
    const Eigen::MatrixXd right = problem.term.target_operators[i] * C;
    residual += (left - right).squaredNorm();
    scale += left.squaredNorm() + right.squaredNorm();
  }
  q.orientation_residual = scale > 0 ? residual / scale : 0;
  const Eigen::MatrixXd gram = C.transpose() * C - Eigen::MatrixXd::Identity(C.cols(), C.cols());
  q.orthogonality_error = gram.norm() / std::sqrt(static_cast<double>(C.cols()));
  return q;
}

// The functional map (k square) of the p2p map that a functional map C (k square) induces: what the fit would
// become after one refinement step, so that candidates are compared as maps, not as unconstrained matrices.
absl::StatusOr<Eigen::MatrixXd> InducedMap(const Eigen::MatrixXd& C, const MeshOperators& source_ops,
                                           const MeshOperators& target_ops, const ZoomOutSamples& samples) {
  const int k = static_cast<int>(C.rows());
  if (!samples.source.empty()) {
    // On the samples: the NN search over every vertex would cost as much as the fit itself.
    const Eigen::MatrixXd source_rows = source_ops.evecs(samples.source, Eigen::seqN(0, k));
    const Eigen::MatrixXd target_rows = target_ops.evecs(samples.target, Eigen::seqN(0, k));
    MESHAE_ASSIGN_OR_RETURN(const std::vector<int> sample_map, PointMapFromFunctionalMap(C, source_rows, target_rows));
    // C = Phi_t(samples)^+ Phi_s(mapped samples) by least squares: the sampled analogue of Phi_t^T M_t Phi_s[T].
    Eigen::MatrixXd mapped(static_cast<int64_t>(sample_map.size()), k);
    for (size_t i = 0; i < sample_map.size(); ++i) mapped.row(i) = source_rows.row(sample_map[i]);
    return Eigen::MatrixXd(target_rows.colPivHouseholderQr().solve(mapped));
  }
  MESHAE_ASSIGN_OR_RETURN(const std::vector<int> map,
                          PointMapFromFunctionalMap(C, source_ops.evecs.leftCols(k), target_ops.evecs.leftCols(k)));
  return FunctionalMapFromPointMap(map, source_ops.evecs, target_ops.evecs, target_ops.mass, k, k);
}


absl::Status CheckMatchOptions(const AxiomaticMatchOptions& options) {
  if (options.k_descriptor_fit < 1 || options.zoomout.k_end < options.k_descriptor_fit) {
    return absl::InvalidArgumentError(absl::StrCat("MatchAxiomatic: need 1 <= k_descriptor_fit <= zoomout.k_end, got ",
                                                   options.k_descriptor_fit, " and ", options.zoomout.k_end));
  }
  if (!(options.orientation_weight >= 0) || !std::isfinite(options.orientation_weight)) {
    return absl::InvalidArgumentError(
        absl::StrCat("MatchAxiomatic: orientation weights must be >= 0, got ", options.orientation_weight));
  }
  for (double w : options.extra_orientation_weights) {
    if (!(w >= 0) || !std::isfinite(w)) {
      return absl::InvalidArgumentError(absl::StrCat("MatchAxiomatic: orientation weights must be >= 0, got ", w));
    }
  }
  if (options.zoomout_samples < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("MatchAxiomatic: zoomout_samples must be >= 0, got ", options.zoomout_samples));
  }
  if (options.orientation_weight > 0 && options.orientation_descriptors < 1) {
    return absl::InvalidArgumentError(absl::StrCat("MatchAxiomatic: orientation_descriptors must be >= 1, got ",
                                                   options.orientation_descriptors));
  }
  return absl::OkStatus();
}

// The options a MatchSide depends on, to refuse a side prepared under others.
bool SameSideOptions(const AxiomaticMatchOptions& a, const AxiomaticMatchOptions& b) {
  return a.k_descriptor_fit == b.k_descriptor_fit && a.wks.num_energies == b.wks.num_energies &&
         a.wks.sigma_factor == b.wks.sigma_factor && a.wks.min_eigenvalue == b.wks.min_eigenvalue &&
         (a.orientation_weight > 0) == (b.orientation_weight > 0) &&
         a.orientation_descriptors == b.orientation_descriptors && a.zoomout_samples == b.zoomout_samples;
}

}  // namespace

absl::StatusOr<MatchSide> PrepareMatchSide(const TriMesh& mesh, const MeshOperators& ops,
                                           const AxiomaticMatchOptions& options) {
  MESHAE_RETURN_IF_ERROR(CheckMatchOptions(options));
  MESHAE_RETURN_IF_ERROR(CheckInputs(mesh, ops, options, "matched"));
  MatchSide side;
  side.options = options;
  side.num_vertices = mesh.num_vertices();
  const int k = options.k_descriptor_fit;
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd wks,
                          WaveKernelSignature(ops.evals, ops.evecs, ops.mass, options.wks));
  MESHAE_ASSIGN_OR_RETURN(side.coefficients, ProjectOntoBasis(ops.evecs, ops.mass, wks, k));
  if (options.orientation_weight > 0) {
    const std::vector<int> cols = SpreadColumns(static_cast<int>(wks.cols()), options.orientation_descriptors);
    MESHAE_ASSIGN_OR_RETURN(side.orientation_operators,
                            OrientationOperators(mesh, ops.evecs.leftCols(k), wks(Eigen::all, cols)));
  }
  if (options.zoomout_samples > 0) {
    // A mesh with fewer vertices than samples is sampled whole (every vertex once).
    const int count = static_cast<int>(std::min<int64_t>(options.zoomout_samples, mesh.num_vertices()));
    MESHAE_ASSIGN_OR_RETURN(side.samples, FarthestPointSampling(mesh.V, count));
  }
  return side;
}

absl::StatusOr<AxiomaticMatch> MatchAxiomatic(const TriMesh& source, const MeshOperators& source_ops,
                                              const TriMesh& target, const MeshOperators& target_ops,
                                              const AxiomaticMatchOptions& options) {
  MESHAE_RETURN_IF_ERROR(CheckMatchOptions(options));
  MESHAE_RETURN_IF_ERROR(CheckInputs(source, source_ops, options, "source"));
  MESHAE_ASSIGN_OR_RETURN(const MatchSide source_side, PrepareMatchSide(source, source_ops, options));
  return MatchAxiomatic(source_side, source_ops, target, target_ops, options);
}

absl::StatusOr<AxiomaticMatch> MatchAxiomatic(const MatchSide& source_side, const MeshOperators& source_ops,
                                              const TriMesh& target, const MeshOperators& target_ops,
                                              const AxiomaticMatchOptions& options) {
  MESHAE_RETURN_IF_ERROR(CheckMatchOptions(options));
  if (!SameSideOptions(source_side.options, options)) {
    return absl::InvalidArgumentError("MatchAxiomatic: the source side was prepared under other options");
  }
  if (source_side.num_vertices != source_ops.num_vertices()) {
    return absl::InvalidArgumentError("MatchAxiomatic: the source side and operators describe different meshes");
  }
  MESHAE_RETURN_IF_ERROR(CheckInputs(target, target_ops, options, "target"));
  std::vector<double> weights = {options.orientation_weight};
  if (options.orientation_weight > 0) {
    for (double w : options.extra_orientation_weights) {
      if (std::find(weights.begin(), weights.end(), w) == weights.end()) weights.push_back(w);
    }
  }

  AxiomaticMatch match;
  Stopwatch watch;
  MESHAE_ASSIGN_OR_RETURN(const MatchSide target_side, PrepareMatchSide(target, target_ops, options));
  const FitProblem problem = MakeFitProblem(source_side, target_side);
  ZoomOutSamples samples;
  samples.source = source_side.samples;
  samples.target = target_side.samples;
  double best_score = std::numeric_limits<double>::infinity();
  for (double w : weights) {
    MESHAE_RETURN_IF_ERROR(CheckCancel(options.cancel));
    MESHAE_ASSIGN_OR_RETURN(Eigen::MatrixXd C, FitAtWeight(problem, source_ops, target_ops, w, options));
    if (weights.size() == 1) {  // nothing to choose between
      match.C_initial_source_to_target = std::move(C);
      match.chosen_orientation_weight = w;
      break;
    }
    MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd induced, InducedMap(C, source_ops, target_ops, samples));
    const double score = Quality(induced, problem).selection_score();
    match.candidate_scores.push_back(score);
    if (score < best_score) {
      best_score = score;
      match.C_initial_source_to_target = std::move(C);
      match.chosen_orientation_weight = w;
    }
  }
  match.seconds.fmap = watch.Lap();

  ZoomOutOptions zoomout = options.zoomout;
  zoomout.k_start = options.k_descriptor_fit;
  zoomout.cancel = options.cancel;
  MESHAE_ASSIGN_OR_RETURN(ZoomOutResult refined,
                          ZoomOut(match.C_initial_source_to_target, source_ops.evecs, target_ops.evecs,
                                  target_ops.mass, zoomout, samples));
  match.target_to_source = std::move(refined.target_to_source);
  match.C_source_to_target = std::move(refined.C_source_to_target);
  const int k = options.k_descriptor_fit;
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd final_at_fit,
                          FunctionalMapFromPointMap(match.target_to_source, source_ops.evecs, target_ops.evecs,
                                                    target_ops.mass, k, k));
  match.quality = Quality(final_at_fit, problem);
  match.seconds.zoomout = watch.Lap();
  return match;
}

AxiomaticMatchOptions RecommendedAxiomaticMatchOptions() {
  AxiomaticMatchOptions options;
  options.orientation_weight = kRecommendedOrientationWeight;
  options.extra_orientation_weights = {0.5, 2.0};
  options.zoomout_samples = 500;
  return options;
}

MeshOperatorOptions MatchingOperatorOptions(const AxiomaticMatchOptions& options, int threads) {
  MeshOperatorOptions ops;
  ops.k_eig = std::max(128, options.zoomout.k_end);
  ops.eigensolver.threads = threads;
  ops.compute_gradients = options.orientation_weight > 0;
  return ops;
}

}  // namespace meshae
