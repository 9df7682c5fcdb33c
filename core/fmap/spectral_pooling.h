// Spectral pooling and unpooling through a shape's canonical latent basis (docs/design.md section 5).
//
// Pooling:   z = pinv(Ytilde_s) Phi_s[:, :k1]^T M_s F_s   (k2 by F), Phi_s M-orthonormal so Phi^T M = Phi^+.
// Unpooling: Phi_t[:, :k1] Ytilde_t z                    (#V_t by F) onto template t.
// pinv(Ytilde) (Ytilde k1 by k2, k1 >= k2) is a truncated-SVD pseudo-inverse: singular values below
// kPoolingRelativeCutoff x the largest are treated as zero. With maps of ordinary quality Ytilde_s = C_ts Ytilde_t
// is far from that (it is close to a scaled orthonormal matrix) and the result is the exact least-squares solution,
// Phi Ytilde z the M-orthogonal projection of F onto span(Phi Ytilde). A bad map (a symmetric shape matched
// rotated, noise) can make C_ts nearly singular, and the exact pinv then amplifies noise into codes far outside
// anything the decoder has seen (measured: a 5-fold star matched axiomatically decoded to coordinates far outside
// its box; docs/results.md, "Figures recorded from earlier measurements"); the cutoff keeps such codes bounded.
#pragma once

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace meshae {

inline constexpr double kPoolingRelativeCutoff = 1e-2;

// `basis` #V by >= k1 (M-orthonormal), `mass` #V, `Ytilde` k1 by k2 with 1 <= k2 <= k1, `features` #V by F.
// InvalidArgument for sizes that do not chain (or k1 < 1) and non-finite inputs; FailedPrecondition when Ytilde is
// zero.
absl::StatusOr<Eigen::MatrixXd> SpectralPool(const Eigen::MatrixXd& basis, const Eigen::VectorXd& mass,
                                             const Eigen::MatrixXd& Ytilde, int k1, const Eigen::MatrixXd& features);

// Pooling as a k2 by #V matrix P, SpectralPool(features) = P features, for an encoder whose features change every
// step while P stays fixed. Same checks as SpectralPool.
absl::StatusOr<Eigen::MatrixXd> SpectralPoolingMatrix(const Eigen::MatrixXd& basis, const Eigen::VectorXd& mass,
                                                      const Eigen::MatrixXd& Ytilde, int k1);

// `template_basis` #V_t by >= k1, `Ytilde_t` k1 by k2, `z` k2 by F. InvalidArgument for sizes that do not chain.
absl::StatusOr<Eigen::MatrixXd> SpectralUnpool(const Eigen::MatrixXd& template_basis, const Eigen::MatrixXd& Ytilde_t,
                                               int k1, const Eigen::MatrixXd& z);

}  // namespace meshae
