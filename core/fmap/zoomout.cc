#include "core/fmap/zoomout.h"

#include <algorithm>

#include <Eigen/QR>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/common/timer.h"
#include "core/fmap/map_conversion.h"

namespace meshae {
namespace {

absl::Status CheckOptions(const ZoomOutOptions& o, const Eigen::MatrixXd& source_basis,
                          const Eigen::MatrixXd& target_basis) {
  if (o.k_start < 1 || o.k_end < o.k_start || o.step < 1) {
    return absl::InvalidArgumentError(absl::StrCat("ZoomOut: need 1 <= k_start <= k_end and step >= 1, got k_start ",
                                                   o.k_start, ", k_end ", o.k_end, ", step ", o.step));
  }
  if (o.k_end > source_basis.cols() || o.k_end > target_basis.cols()) {
    return absl::InvalidArgumentError(absl::StrCat("ZoomOut: k_end = ", o.k_end, " exceeds the bases (source ",
                                                   source_basis.cols(), ", target ", target_basis.cols(),
                                                   " eigenfunctions)"));
  }
  return absl::OkStatus();
}

absl::Status CheckSubset(const std::vector<int>& subset, int64_t n, const char* which) {
  for (size_t i = 0; i < subset.size(); ++i) {
    if (subset[i] < 0 || subset[i] >= n) {
      return absl::InvalidArgumentError(absl::StrCat("ZoomOut: ", which, " sample ", i, " is vertex ", subset[i],
                                                     ", not in [0, ", n, ")"));
    }
  }
  return absl::OkStatus();
}

// The iterations of accelerated ZoomOut on the vertex subsets; returns C at k_end.
absl::StatusOr<Eigen::MatrixXd> IterateOnSamples(Eigen::MatrixXd C, const Eigen::MatrixXd& source_basis,
                                                 const Eigen::MatrixXd& target_basis, const ZoomOutOptions& options,
                                                 const ZoomOutSamples& samples, ZoomOutResult& result) {
  const Eigen::MatrixXd phi_s = source_basis(samples.source, Eigen::all);
  const Eigen::MatrixXd phi_t = target_basis(samples.target, Eigen::all);
  // Weighted least squares as ordinary least squares on rows scaled by sqrt(weight).
  Eigen::VectorXd row_scale = Eigen::VectorXd::Ones(samples.target.size());
  if (samples.target_weights.size() != 0) row_scale = samples.target_weights.cwiseSqrt();
  const Eigen::MatrixXd phi_t_scaled = row_scale.asDiagonal() * phi_t;
  const Eigen::Index num_targets = static_cast<Eigen::Index>(samples.target.size());
  int k = options.k_start;
  while (k < options.k_end) {
    MESHAE_RETURN_IF_ERROR(CheckCancel(options.cancel));
    Stopwatch nn;
    MESHAE_ASSIGN_OR_RETURN(const std::vector<int> nearest,
                            PointMapFromFunctionalMap(C, phi_s, phi_t, options.nearest_neighbors));
    result.nearest_neighbor_seconds += nn.Seconds();
    k = std::min(k + options.step, options.k_end);
    Eigen::MatrixXd pulled(num_targets, k);
    for (Eigen::Index i = 0; i < num_targets; ++i) pulled.row(i) = phi_s.row(nearest[i]).head(k);
    // Least squares on the subset: Phi_t[St, :k] C = Phi_s[T(St), :k].
    C = phi_t_scaled.leftCols(k).householderQr().solve(row_scale.asDiagonal() * pulled);
    ++result.iterations;
  }
  return C;
}

// Checks the optional sample subsets (empty = exact ZoomOut).
absl::Status CheckSamples(const ZoomOutSamples& samples, const ZoomOutOptions& options,
                          const Eigen::MatrixXd& source_basis, const Eigen::MatrixXd& target_basis) {
  if (samples.source.empty() && samples.target.empty()) return absl::OkStatus();
  if (samples.source.empty() || static_cast<int64_t>(samples.target.size()) < options.k_end) {
    return absl::InvalidArgumentError(absl::StrCat("ZoomOut: samples need a non-empty source subset and at least "
                                                   "k_end = ", options.k_end, " target vertices; got ",
                                                   samples.source.size(), " and ", samples.target.size()));
  }
  MESHAE_RETURN_IF_ERROR(CheckSubset(samples.source, source_basis.rows(), "source"));
  MESHAE_RETURN_IF_ERROR(CheckSubset(samples.target, target_basis.rows(), "target"));
  const Eigen::VectorXd& w = samples.target_weights;
  if (w.size() != 0 && (w.size() != static_cast<Eigen::Index>(samples.target.size()) || !w.allFinite() ||
                        (w.array() <= 0).any())) {
    return absl::InvalidArgumentError(absl::StrCat("ZoomOut: target_weights needs ", samples.target.size(),
                                                   " positive finite entries, got ", w.size()));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<ZoomOutResult> ZoomOut(const Eigen::MatrixXd& C_source_to_target_initial,
                                      const Eigen::MatrixXd& source_basis, const Eigen::MatrixXd& target_basis,
                                      const Eigen::VectorXd& target_mass, const ZoomOutOptions& options,
                                      const ZoomOutSamples& samples) {
  MESHAE_RETURN_IF_ERROR(CheckOptions(options, source_basis, target_basis));
  MESHAE_RETURN_IF_ERROR(CheckSamples(samples, options, source_basis, target_basis));
  const bool sampled = !samples.source.empty();
  if (C_source_to_target_initial.rows() != options.k_start || C_source_to_target_initial.cols() != options.k_start) {
    return absl::InvalidArgumentError(absl::StrCat("ZoomOut: initial C_source_to_target is ",
                                                   C_source_to_target_initial.rows(), " by ",
                                                   C_source_to_target_initial.cols(), ", expected k_start = ",
                                                   options.k_start, " square"));
  }
  if (target_mass.size() != target_basis.rows()) {
    return absl::InvalidArgumentError(absl::StrCat("ZoomOut: target mass has ", target_mass.size(),
                                                   " entries, target basis ", target_basis.rows(), " rows"));
  }
  Stopwatch total;
  ZoomOutResult result;
  Eigen::MatrixXd C = C_source_to_target_initial;
  if (sampled) {
    MESHAE_ASSIGN_OR_RETURN(C, IterateOnSamples(std::move(C), source_basis, target_basis, options, samples, result));
  }
  int k = sampled ? options.k_end : options.k_start;
  while (true) {
    MESHAE_RETURN_IF_ERROR(CheckCancel(options.cancel));
    Stopwatch nn;
    MESHAE_ASSIGN_OR_RETURN(result.target_to_source,
                            PointMapFromFunctionalMap(C, source_basis, target_basis, options.nearest_neighbors));
    result.nearest_neighbor_seconds += nn.Seconds();
    if (k >= options.k_end) break;
    k = std::min(k + options.step, options.k_end);
    MESHAE_ASSIGN_OR_RETURN(
        C, FunctionalMapFromPointMap(result.target_to_source, source_basis, target_basis, target_mass, k, k));
    ++result.iterations;
  }
  result.C_source_to_target = std::move(C);
  result.seconds = total.Seconds();
  return result;
}

absl::StatusOr<ZoomOutResult> ZoomOutFromPointMap(const std::vector<int>& target_to_source,
                                                  const Eigen::MatrixXd& source_basis,
                                                  const Eigen::MatrixXd& target_basis,
                                                  const Eigen::VectorXd& target_mass, const ZoomOutOptions& options,
                                                  const ZoomOutSamples& samples) {
  MESHAE_RETURN_IF_ERROR(CheckOptions(options, source_basis, target_basis));
  MESHAE_RETURN_IF_ERROR(CheckSamples(samples, options, source_basis, target_basis));
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd C,
                          FunctionalMapFromPointMap(target_to_source, source_basis, target_basis, target_mass,
                                                    options.k_start, options.k_start));
  return ZoomOut(C, source_basis, target_basis, target_mass, options, samples);
}

}  // namespace meshae
