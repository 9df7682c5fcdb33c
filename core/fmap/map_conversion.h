// Conversions between point-to-point maps and functional maps (docs/design.md section 2). A p2p map is a pull-back
// target_to_source (length #V_t, target_to_source[v] = vertex of the source); the functional map it induces is
// C_source_to_target = Phi_t^T M_t Phi_s[target_to_source, :] (k_t by k_s), and back, target_to_source[v] is the
// nearest row of Phi_s[:, :k_s] C^T to Phi_t[v, :k_t].
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/fmap/nearest_neighbors.h"

namespace meshae {

// C_source_to_target of size k_target by k_source. `source_basis` is #V_s by >= k_source, `target_basis`
// #V_t by >= k_target (M-orthonormal), `target_mass` #V_t. InvalidArgument for sizes out of range, a map of the
// wrong length or an entry outside [0, #V_s).
absl::StatusOr<Eigen::MatrixXd> FunctionalMapFromPointMap(const std::vector<int>& target_to_source,
                                                          const Eigen::MatrixXd& source_basis,
                                                          const Eigen::MatrixXd& target_basis,
                                                          const Eigen::VectorXd& target_mass, int k_source,
                                                          int k_target);

// target_to_source from C_source_to_target (k_t by k_s, its size picks the basis columns used). InvalidArgument
// when C is empty or larger than either basis.
absl::StatusOr<std::vector<int>> PointMapFromFunctionalMap(const Eigen::MatrixXd& C_source_to_target,
                                                           const Eigen::MatrixXd& source_basis,
                                                           const Eigen::MatrixXd& target_basis,
                                                           const NearestNeighborOptions& options = {});

}  // namespace meshae
