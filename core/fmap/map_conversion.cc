#include "core/fmap/map_conversion.h"

#include "absl/strings/str_cat.h"

namespace meshae {

absl::StatusOr<Eigen::MatrixXd> FunctionalMapFromPointMap(const std::vector<int>& target_to_source,
                                                          const Eigen::MatrixXd& source_basis,
                                                          const Eigen::MatrixXd& target_basis,
                                                          const Eigen::VectorXd& target_mass, int k_source,
                                                          int k_target) {
  if (k_source < 1 || k_source > source_basis.cols()) {
    return absl::InvalidArgumentError(
        absl::StrCat("p2p -> fmap: k_source = ", k_source, " outside [1, ", source_basis.cols(), "]"));
  }
  if (k_target < 1 || k_target > target_basis.cols()) {
    return absl::InvalidArgumentError(
        absl::StrCat("p2p -> fmap: k_target = ", k_target, " outside [1, ", target_basis.cols(), "]"));
  }
  const int64_t nt = target_basis.rows(), ns = source_basis.rows();
  if (static_cast<int64_t>(target_to_source.size()) != nt || target_mass.size() != nt) {
    return absl::InvalidArgumentError(absl::StrCat("p2p -> fmap: target_to_source has ", target_to_source.size(),
                                                   " entries, target mass ", target_mass.size(),
                                                   ", target basis ", nt, " rows"));
  }
  // Pulled-back source functions, weighted by the target mass: Phi_t^T (M_t Phi_s[T, :]).
  Eigen::MatrixXd pulled(nt, k_source);
  for (int64_t v = 0; v < nt; ++v) {
    const int u = target_to_source[v];
    if (u < 0 || u >= ns) {
      return absl::InvalidArgumentError(
          absl::StrCat("p2p -> fmap: target vertex ", v, " maps to source vertex ", u, ", not in [0, ", ns, ")"));
    }
    pulled.row(v) = target_mass[v] * source_basis.row(u).head(k_source);
  }
  return target_basis.leftCols(k_target).transpose() * pulled;
}

absl::StatusOr<std::vector<int>> PointMapFromFunctionalMap(const Eigen::MatrixXd& C_source_to_target,
                                                           const Eigen::MatrixXd& source_basis,
                                                           const Eigen::MatrixXd& target_basis,
                                                           const NearestNeighborOptions& options) {
  const Eigen::Index kt = C_source_to_target.rows(), ks = C_source_to_target.cols();
  if (kt < 1 || ks < 1 || ks > source_basis.cols() || kt > target_basis.cols()) {
    return absl::InvalidArgumentError(absl::StrCat("fmap -> p2p: C_source_to_target is ", kt, " by ", ks,
                                                   "; needs 1..", target_basis.cols(), " (target basis) by 1..",
                                                   source_basis.cols(), " (source basis)"));
  }
  // Points: the source embedding carried into the target's coefficient space, Phi_s C^T (#V_s by k_t).
  const Eigen::MatrixXd points = source_basis.leftCols(ks) * C_source_to_target.transpose();
  return NearestNeighbors(points, target_basis.leftCols(kt), options);
}

}  // namespace meshae
