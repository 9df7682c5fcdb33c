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

namespace {

absl::Status CheckOperatorTerm(const OperatorCommutativityTerm& term, Eigen::Index ks, Eigen::Index kt) {
  if (!(term.weight >= 0) || !std::isfinite(term.weight)) {
    return absl::InvalidArgumentError(
        absl::StrCat("functional map: operator weight must be finite and >= 0, got ", term.weight));
  }
  if (term.source_operators.size() != term.target_operators.size()) {
    return absl::InvalidArgumentError(absl::StrCat("functional map: ", term.source_operators.size(),
                                                   " source operators vs ", term.target_operators.size(),
                                                   " target operators"));
  }
  for (size_t i = 0; i < term.source_operators.size(); ++i) {
    const Eigen::MatrixXd& os = term.source_operators[i];
    const Eigen::MatrixXd& ot = term.target_operators[i];
    if (os.rows() != ks || os.cols() != ks || ot.rows() != kt || ot.cols() != kt) {
      return absl::InvalidArgumentError(absl::StrCat("functional map: operator pair ", i, " is ", os.rows(), "x",
                                                     os.cols(), " / ", ot.rows(), "x", ot.cols(), ", need ", ks,
                                                     "x", ks, " / ", kt, "x", kt));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckSizes(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::VectorXd& evals_s,
                        const Eigen::VectorXd& evals_t, const FunctionalMapSolveOptions& options) {
  if (evals_s.size() != A.rows() || evals_t.size() != B.rows()) {
    return absl::InvalidArgumentError(absl::StrCat("functional map: ", A.rows(), " source coefficient rows vs ",
                                                   evals_s.size(), " eigenvalues, ", B.rows(),
                                                   " target coefficient rows vs ", evals_t.size(), " eigenvalues"));
  }
  if (A.cols() != B.cols() || A.cols() == 0) {
    return absl::InvalidArgumentError(absl::StrCat("functional map: descriptor counts differ or are zero: source ",
                                                   A.cols(), ", target ", B.cols()));
  }
  if (!(options.mu >= 0) || !std::isfinite(options.mu)) {
    return absl::InvalidArgumentError(absl::StrCat("functional map: mu must be finite and >= 0, got ", options.mu));
  }
  return absl::OkStatus();
}

// The checks both the joint solve and the energy start with.
absl::Status CheckJointInputs(const Eigen::MatrixXd& source_coefficients, const Eigen::MatrixXd& target_coefficients,
                              const Eigen::VectorXd& source_eigenvalues, const Eigen::VectorXd& target_eigenvalues,
                              const OperatorCommutativityTerm& term, const FunctionalMapSolveOptions& options) {
  MESHAE_RETURN_IF_ERROR(
      CheckSizes(source_coefficients, target_coefficients, source_eigenvalues, target_eigenvalues, options));
  return CheckOperatorTerm(term, source_coefficients.rows(), target_coefficients.rows());
}

}  // namespace

absl::StatusOr<Eigen::MatrixXd> SolveFunctionalMapWithOperators(const Eigen::MatrixXd& source_coefficients,
                                                                const Eigen::MatrixXd& target_coefficients,
                                                                const Eigen::VectorXd& source_eigenvalues,
                                                                const Eigen::VectorXd& target_eigenvalues,
                                                                const OperatorCommutativityTerm& term,
                                                                const FunctionalMapSolveOptions& options) {
  const Eigen::Index ks = source_coefficients.rows(), kt = target_coefficients.rows();
  MESHAE_RETURN_IF_ERROR(CheckJointInputs(source_coefficients, target_coefficients, source_eigenvalues,
                                          target_eigenvalues, term, options));
  if (term.weight == 0 || term.source_operators.empty()) {
    return SolveFunctionalMap(source_coefficients, target_coefficients, source_eigenvalues, target_eigenvalues,
                              options);
  }
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd mask,
                          LaplacianCommutativityMask(source_eigenvalues, target_eigenvalues, options.mask));
  // Unknown x = vec(C), column-major: entry (r, c) at r + k_t c, so vec(C X) = (X^T kron I) x and
  // vec(Y C) = (I kron Y) x. With T_i = O_s^T kron I - I kron O_t, the normal matrix is
  //   AA^T kron I + mu diag(vec(mask)) + w sum_i T_i^T T_i,
  //   T_i^T T_i = O_s O_s^T kron I + I kron O_t^T O_t - O_s kron O_t - O_s^T kron O_t^T,
  // and the right-hand side is vec(B A^T).
  const Eigen::Index n = ks * kt;
  const Eigen::MatrixXd& A = source_coefficients;
  Eigen::MatrixXd source_gram = A * A.transpose();  // k_s by k_s, the left factor of every "kron I" block
  Eigen::MatrixXd target_gram = Eigen::MatrixXd::Zero(kt, kt);
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  const double w = term.weight;
  for (size_t i = 0; i < term.source_operators.size(); ++i) {
    const Eigen::MatrixXd& os = term.source_operators[i];
    const Eigen::MatrixXd& ot = term.target_operators[i];
    source_gram += w * os * os.transpose();
    target_gram += w * ot.transpose() * ot;
    for (Eigen::Index c2 = 0; c2 < ks; ++c2) {
      for (Eigen::Index c1 = 0; c1 < ks; ++c1) {
        // Block (c1, c2) of -(O_s kron O_t) - (O_s^T kron O_t^T).
        H.block(c1 * kt, c2 * kt, kt, kt).noalias() -= (w * os(c1, c2)) * ot + (w * os(c2, c1)) * ot.transpose();
      }
    }
  }
  for (Eigen::Index c2 = 0; c2 < ks; ++c2) {
    for (Eigen::Index c1 = 0; c1 < ks; ++c1) {
      H.block(c1 * kt, c2 * kt, kt, kt).diagonal().array() += source_gram(c1, c2);
    }
    H.block(c2 * kt, c2 * kt, kt, kt) += target_gram;
  }
  H.diagonal() += options.mu * Eigen::Map<const Eigen::VectorXd>(mask.data(), n);
  const Eigen::MatrixXd rhs = target_coefficients * A.transpose();  // k_t by k_s: B A^T
  Eigen::LLT<Eigen::MatrixXd> llt(H);
  if (llt.info() != Eigen::Success) {
    return absl::InvalidArgumentError(absl::StrCat("functional map: the joint system is not positive definite (mu = ",
                                                   options.mu, ", ", A.cols(), " descriptors for ", ks,
                                                   " source basis functions)"));
  }
  const Eigen::VectorXd x = llt.solve(Eigen::Map<const Eigen::VectorXd>(rhs.data(), n));
  return Eigen::MatrixXd(Eigen::Map<const Eigen::MatrixXd>(x.data(), kt, ks));
}

absl::StatusOr<double> FunctionalMapEnergy(const Eigen::MatrixXd& C, const Eigen::MatrixXd& source_coefficients,
                                           const Eigen::MatrixXd& target_coefficients,
                                           const Eigen::VectorXd& source_eigenvalues,
                                           const Eigen::VectorXd& target_eigenvalues,
                                           const OperatorCommutativityTerm& term,
                                           const FunctionalMapSolveOptions& options) {
  const Eigen::Index ks = source_coefficients.rows(), kt = target_coefficients.rows();
  MESHAE_RETURN_IF_ERROR(CheckJointInputs(source_coefficients, target_coefficients, source_eigenvalues,
                                          target_eigenvalues, term, options));
  if (C.rows() != kt || C.cols() != ks) {
    return absl::InvalidArgumentError(
        absl::StrCat("functional map: C is ", C.rows(), "x", C.cols(), ", need ", kt, "x", ks));
  }
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd mask,
                          LaplacianCommutativityMask(source_eigenvalues, target_eigenvalues, options.mask));
  double energy = (C * source_coefficients - target_coefficients).squaredNorm() +
                  options.mu * (mask.array() * C.array().square()).sum();
  for (size_t i = 0; i < term.source_operators.size(); ++i) {
    energy += term.weight * (C * term.source_operators[i] - term.target_operators[i] * C).squaredNorm();
  }
  return energy;
}

}  // namespace meshae
