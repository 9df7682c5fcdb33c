#include "core/fmap/functional_map.h"

#include <cmath>

#include <Eigen/Cholesky>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"

namespace meshae {
namespace {

absl::Status CheckSpectrum(const Eigen::VectorXd& evals, const char* which) {
  if (evals.size() == 0) return absl::InvalidArgumentError(absl::StrCat("functional map: empty ", which, " spectrum"));
  for (Eigen::Index i = 0; i < evals.size(); ++i) {
    if (!std::isfinite(evals[i]) || evals[i] < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("functional map: ", which, " eigenvalue ", i, " is ", evals[i], " (must be finite, >= 0)"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<Eigen::MatrixXd> LaplacianCommutativityMask(const Eigen::VectorXd& source_eigenvalues,
                                                           const Eigen::VectorXd& target_eigenvalues,
                                                           LaplacianMaskKind kind) {
  MESHAE_RETURN_IF_ERROR(CheckSpectrum(source_eigenvalues, "source"));
  MESHAE_RETURN_IF_ERROR(CheckSpectrum(target_eigenvalues, "target"));
  const Eigen::Index ks = source_eigenvalues.size(), kt = target_eigenvalues.size();
  Eigen::MatrixXd mask(kt, ks);
  if (kind == LaplacianMaskKind::kPlain) {
    for (Eigen::Index c = 0; c < ks; ++c) {
      mask.col(c) = (target_eigenvalues.array() - source_eigenvalues[c]).square().matrix();
    }
    return mask;
  }
  // Joint scaling keeps the two spectra comparable; a spectrum of zeros (a single constant function) stays zero.
  const double scale = std::max(source_eigenvalues.maxCoeff(), target_eigenvalues.maxCoeff());
  auto resolvent = [scale](const Eigen::VectorXd& evals, Eigen::ArrayXd& re, Eigen::ArrayXd& im) {
    Eigen::ArrayXd g = Eigen::ArrayXd::Zero(evals.size());
    if (scale > 0) g = (evals.array() / scale).sqrt();
    const Eigen::ArrayXd denom = g.square() + 1.0;
    re = g / denom;
    im = 1.0 / denom;
  };
  Eigen::ArrayXd re_s, im_s, re_t, im_t;
  resolvent(source_eigenvalues, re_s, im_s);
  resolvent(target_eigenvalues, re_t, im_t);
  for (Eigen::Index c = 0; c < ks; ++c) {
    mask.col(c) = ((re_t - re_s[c]).square() + (im_t - im_s[c]).square()).matrix();
  }
  return mask;
}

absl::StatusOr<Eigen::MatrixXd> SolveFunctionalMap(const Eigen::MatrixXd& source_coefficients,
                                                   const Eigen::MatrixXd& target_coefficients,
                                                   const Eigen::VectorXd& source_eigenvalues,
                                                   const Eigen::VectorXd& target_eigenvalues,
                                                   const FunctionalMapSolveOptions& options) {
  const Eigen::Index ks = source_coefficients.rows(), kt = target_coefficients.rows();
  if (source_eigenvalues.size() != ks || target_eigenvalues.size() != kt) {
    return absl::InvalidArgumentError(absl::StrCat(
        "functional map: ", ks, " source coefficient rows vs ", source_eigenvalues.size(), " eigenvalues, ", kt,
        " target coefficient rows vs ", target_eigenvalues.size(), " eigenvalues"));
  }
  if (source_coefficients.cols() != target_coefficients.cols() || source_coefficients.cols() == 0) {
    return absl::InvalidArgumentError(absl::StrCat("functional map: descriptor counts differ or are zero: source ",
                                                   source_coefficients.cols(), ", target ",
                                                   target_coefficients.cols()));
  }
  if (!(options.mu >= 0) || !std::isfinite(options.mu)) {
    return absl::InvalidArgumentError(absl::StrCat("functional map: mu must be finite and >= 0, got ", options.mu));
  }
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd mask,
                          LaplacianCommutativityMask(source_eigenvalues, target_eigenvalues, options.mask));
  const Eigen::MatrixXd& A = source_coefficients;
  const Eigen::MatrixXd AAt = A * A.transpose();                  // k_s by k_s, shared by every row
  const Eigen::MatrixXd rhs = A * target_coefficients.transpose();  // k_s by k_t: column r is A B_r^T
  Eigen::MatrixXd C(kt, ks);
  Eigen::MatrixXd system(ks, ks);
  Eigen::LLT<Eigen::MatrixXd> llt;
  for (Eigen::Index r = 0; r < kt; ++r) {
    system = AAt;
    system.diagonal() += options.mu * mask.row(r).transpose();
    llt.compute(system);
    if (llt.info() != Eigen::Success) {
      return absl::InvalidArgumentError(absl::StrCat(
          "functional map: the system of row ", r, " is not positive definite (mu = ", options.mu,
          ", ", A.cols(), " descriptors for ", ks, " source basis functions)"));
    }
    C.row(r) = llt.solve(rhs.col(r)).transpose();
  }
  return C;
}

absl::StatusOr<Eigen::MatrixXd> ProjectOntoBasis(const Eigen::MatrixXd& basis, const Eigen::VectorXd& mass,
                                                 const Eigen::MatrixXd& functions, int k) {
  if (k < 1 || k > basis.cols()) {
    return absl::InvalidArgumentError(
        absl::StrCat("projection: k = ", k, " outside [1, ", basis.cols(), "] (basis size)"));
  }
  if (mass.size() != basis.rows() || functions.rows() != basis.rows()) {
    return absl::InvalidArgumentError(absl::StrCat("projection: basis has ", basis.rows(), " rows, mass ",
                                                   mass.size(), ", functions ", functions.rows()));
  }
  return basis.leftCols(k).transpose() * (mass.asDiagonal() * functions);
}

absl::StatusOr<Eigen::MatrixXd> FunctionalMapFromDescriptors(const MeshOperators& source,
                                                             const Eigen::MatrixXd& source_descriptors,
                                                             const MeshOperators& target,
                                                             const Eigen::MatrixXd& target_descriptors,
                                                             int k_source, int k_target,
                                                             const FunctionalMapSolveOptions& options) {
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd A,
                          ProjectOntoBasis(source.evecs, source.mass, source_descriptors, k_source));
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd B,
                          ProjectOntoBasis(target.evecs, target.mass, target_descriptors, k_target));
  return SolveFunctionalMap(A, B, source.evals.head(k_source), target.evals.head(k_target), options);
}

}  // namespace meshae
