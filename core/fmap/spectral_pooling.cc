#include "core/fmap/spectral_pooling.h"

#include <Eigen/SVD>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"

namespace meshae {
namespace {

absl::Status CheckBasis(const Eigen::MatrixXd& basis, const Eigen::MatrixXd& Ytilde, int k1) {
  if (k1 < 1) return absl::InvalidArgumentError(absl::StrCat("k1 must be >= 1, got ", k1));
  if (basis.cols() < k1) {
    return absl::InvalidArgumentError(absl::StrCat("basis has ", basis.cols(), " columns, k1 = ", k1));
  }
  if (Ytilde.rows() != k1 || Ytilde.cols() < 1 || Ytilde.cols() > k1) {
    return absl::InvalidArgumentError(
        absl::StrCat("Ytilde is ", Ytilde.rows(), " by ", Ytilde.cols(), ", expected ", k1, " by k2 in [1, ", k1, "]"));
  }
  return absl::OkStatus();
}

// pinv(Ytilde) (k2 by k1) with singular values below kPoolingRelativeCutoff x the largest treated as zero.
absl::StatusOr<Eigen::MatrixXd> TruncatedPseudoInverse(const Eigen::MatrixXd& Ytilde) {
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Ytilde, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd& sigma = svd.singularValues();
  if (!(sigma.size() > 0 && sigma[0] > 0)) {
    return absl::FailedPreconditionError(absl::StrCat("Ytilde (", Ytilde.rows(), " by ", Ytilde.cols(), ") is zero"));
  }
  Eigen::VectorXd inverse = Eigen::VectorXd::Zero(sigma.size());
  for (Eigen::Index i = 0; i < sigma.size(); ++i) {
    if (sigma[i] > kPoolingRelativeCutoff * sigma[0]) inverse[i] = 1.0 / sigma[i];
  }
  return Eigen::MatrixXd(svd.matrixV() * inverse.asDiagonal() * svd.matrixU().transpose());
}

}  // namespace

absl::StatusOr<Eigen::MatrixXd> SpectralPoolingMatrix(const Eigen::MatrixXd& basis, const Eigen::VectorXd& mass,
                                                      const Eigen::MatrixXd& Ytilde, int k1) {
  if (absl::Status s = CheckBasis(basis, Ytilde, k1); !s.ok()) return s;
  if (mass.size() != basis.rows()) {
    return absl::InvalidArgumentError(absl::StrCat("mass has ", mass.size(), " entries, basis ", basis.rows(), " rows"));
  }
  if (!Ytilde.allFinite() || !mass.allFinite() || !basis.leftCols(k1).allFinite()) {
    return absl::InvalidArgumentError("spectral pooling matrix of non-finite values");
  }
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd pinv, TruncatedPseudoInverse(Ytilde));
  return Eigen::MatrixXd(pinv * (basis.leftCols(k1).transpose() * mass.asDiagonal()));
}

absl::StatusOr<Eigen::MatrixXd> SpectralPool(const Eigen::MatrixXd& basis, const Eigen::VectorXd& mass,
                                             const Eigen::MatrixXd& Ytilde, int k1, const Eigen::MatrixXd& features) {
  if (absl::Status s = CheckBasis(basis, Ytilde, k1); !s.ok()) return s;
  if (mass.size() != basis.rows()) {
    return absl::InvalidArgumentError(absl::StrCat("mass has ", mass.size(), " entries, basis ", basis.rows(), " rows"));
  }
  if (features.rows() != basis.rows()) {
    return absl::InvalidArgumentError(
        absl::StrCat("features have ", features.rows(), " rows, basis ", basis.rows()));
  }
  const Eigen::MatrixXd coefficients = basis.leftCols(k1).transpose() * (mass.asDiagonal() * features);  // k1 by F
  if (!Ytilde.allFinite() || !coefficients.allFinite()) {
    return absl::InvalidArgumentError("spectral pooling of non-finite values");
  }
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd pinv, TruncatedPseudoInverse(Ytilde));
  return Eigen::MatrixXd(pinv * coefficients);
}

absl::StatusOr<Eigen::MatrixXd> SpectralUnpool(const Eigen::MatrixXd& template_basis, const Eigen::MatrixXd& Ytilde_t,
                                               int k1, const Eigen::MatrixXd& z) {
  if (absl::Status s = CheckBasis(template_basis, Ytilde_t, k1); !s.ok()) return s;
  if (z.rows() != Ytilde_t.cols()) {
    return absl::InvalidArgumentError(absl::StrCat("z has ", z.rows(), " rows, Ytilde ", Ytilde_t.cols(), " columns"));
  }
  return Eigen::MatrixXd(template_basis.leftCols(k1) * (Ytilde_t * z));
}

}  // namespace meshae
