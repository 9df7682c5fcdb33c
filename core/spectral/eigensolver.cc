#include "core/spectral/eigensolver.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <optional>
#include <thread>
#include <vector>

#include <Eigen/CholmodSupport>
#include <Eigen/Eigenvalues>
#include <Eigen/SparseCholesky>
#include <Spectra/SymEigsShiftSolver.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/status_macros.h"
#include "core/common/timer.h"
#include "core/spectral/eigensolver_block.h"
#include "core/spectral/eigensolver_internal.h"
#include "core/spectral/eigensolver_ldlt.h"
#include "core/spectral/eigensolver_sliced.h"

namespace meshae {
namespace {

using eigensolver_internal::CholmodSolver;
using eigensolver_internal::EigenLdltSolver;
using eigensolver_internal::Finish;
using eigensolver_internal::ShiftedSolver;
using eigensolver_internal::ShiftInvertOperator;
using eigensolver_internal::SolveSliced;

absl::StatusOr<EigenBasis> SolveDense(const LaplacianAndMass& lm, int k) {
  const Eigen::VectorXd inv_sqrt_mass = lm.M.cwiseSqrt().cwiseInverse();
  Eigen::MatrixXd A = Eigen::MatrixXd(lm.L);
  A = inv_sqrt_mass.asDiagonal() * A * inv_sqrt_mass.asDiagonal();
  A = 0.5 * (A + A.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(A);
  if (solver.info() != Eigen::Success) {
    return absl::InternalError(absl::StrFormat("dense eigensolver failed on a %d-vertex mesh", lm.M.size()));
  }
  EigenBasis basis;
  basis.dense = true;
  basis.attempts = 1;
  basis.values = solver.eigenvalues().head(k);
  basis.vectors = inv_sqrt_mass.asDiagonal() * solver.eigenvectors().leftCols(k);
  Finish(basis);
  return basis;
}


struct BlockShape {
  int block, basis, keep;
};

BlockShape ChooseBlockShape(const EigensolverOptions& options, Eigen::Index n, int nev) {
  BlockShape shape;
  shape.block = options.block_size > 0 ? options.block_size : 4;
  shape.keep = nev + std::max(shape.block, nev / 4);
  shape.basis = options.krylov_dimension > 0 ? options.krylov_dimension : shape.keep + std::max(2 * shape.block, nev);
  shape.basis = std::max(shape.basis, shape.keep + shape.block);
  // The basis and the next block must fit in n with room to spare; shrink everything for small meshes.
  const int limit = static_cast<int>(std::min<Eigen::Index>(n / 2, std::numeric_limits<int>::max()));
  if (shape.basis + shape.block > limit) {
    shape.basis = std::max(limit - shape.block, shape.keep + shape.block);
  }
  return shape;
}

// Eigenvalues below tau of L phi = lambda M phi, by the inertia of L - tau M (Sylvester); -1 if tau hits a pivot.
int64_t CountBelow(const LaplacianAndMass& lm, double tau, SparseLdlt& ldlt) {
  SparseMatrixD K = lm.L;
  for (Eigen::Index i = 0; i < K.rows(); ++i) K.coeffRef(i, i) -= tau * lm.M(i);
  return ldlt.Factor(K) ? ldlt.negative_pivots() : -1;
}

// One shift, block Lanczos (eigensolver_block.h) on (A - sigma I)^-1 with our LDL^T solves, then an inertia count
// that proves no eigenvalue below the k-th was missed.
absl::StatusOr<EigenBasis> SolveBlock(const LaplacianAndMass& lm, const EigensolverOptions& options, double shift) {
  const Eigen::Index n = lm.M.size();
  const int k = options.k;
  const int threads = std::max(1, options.threads);
  ScopedBlasThreads blas_threads(threads);
  Stopwatch watch;
  SparseMatrixD K = lm.L;
  for (Eigen::Index i = 0; i < n; ++i) K.coeffRef(i, i) -= shift * lm.M(i);
  SparseLdlt ldlt;
  if (!ldlt.Factor(K) || ldlt.negative_pivots() != 0) {
    return absl::InternalError(absl::StrFormat("L - sigma M with sigma = %g is not positive definite", shift));
  }
  const double factor_seconds = watch.Lap();

  const Eigen::VectorXd sqrt_mass = lm.M.cwiseSqrt();
  auto apply = [&](Eigen::Ref<Eigen::MatrixXd> X) {
    CancelPoint(options.cancel);  // on the driving thread, before the solve's threads start
    X = sqrt_mass.asDiagonal() * X;
    ldlt.Solve(X, threads);
    X = sqrt_mass.asDiagonal() * X;
  };
  BlockLanczosOptions bo;
  bo.nev = k + 1;  // one more than asked: the gap above the k-th eigenvalue places the inertia count
  const BlockShape shape = ChooseBlockShape(options, n, bo.nev);
  bo.block_size = shape.block;
  bo.basis_size = shape.basis;
  bo.keep = shape.keep;
  bo.tolerance = options.tolerance;
  bo.max_restarts = options.max_restarts;
  bo.threads = threads;
  absl::StatusOr<BlockLanczosResult> run = BlockLanczos(n, apply, bo);
  if (!run.ok()) return run.status();
  const double lanczos_seconds = watch.Lap();

  // lambda = sigma + 1 / theta, ascending. Place tau in the widest gap between converged eigenvalues at or above
  // the k-th: the inertia at tau must equal the number of converged eigenvalues below it.
  const int converged = run->converged;
  Eigen::VectorXd lambda(converged);
  for (int i = 0; i < converged; ++i) lambda(i) = shift + 1.0 / run->theta(i);
  int gap_at = k - 1;
  double widest = -1;
  for (int i = k - 1; i + 1 < converged; ++i) {
    const double gap = (lambda(i + 1) - lambda(i)) / std::max(std::abs(lambda(i + 1)), 1e-300);
    if (gap > widest) {
      widest = gap;
      gap_at = i;
    }
  }
  if (!(widest > 1e-9)) {
    return absl::InternalError(absl::StrFormat("no gap above the %d-th eigenvalue to verify the count at", k));
  }
  const double tau = 0.5 * (lambda(gap_at) + lambda(gap_at + 1));
  const int64_t below = CountBelow(lm, tau, ldlt);
  if (below != gap_at + 1) {
    return absl::InternalError(absl::StrFormat(
        "inertia count: %d eigenvalues below %g, block Lanczos found %d (missed eigenpairs)", below, tau, gap_at + 1));
  }

  EigenBasis basis;
  basis.values = lambda.head(k);
  basis.vectors = sqrt_mass.cwiseInverse().asDiagonal() * run->vectors.leftCols(k);
  basis.shift = shift;
  basis.attempts = 1;
  basis.operator_applications = run->applications;
  basis.factorization_seconds = factor_seconds;
  basis.lanczos_seconds = lanczos_seconds;
  basis.verification_seconds = watch.Lap();
  basis.count_verified = true;
  basis.block_lanczos = true;
  Finish(basis);
  return basis;
}

absl::StatusOr<EigenBasis> SolveWithFallbacks(const LaplacianAndMass& lm, const EigensolverOptions& options);

}  // namespace

absl::StatusOr<EigenBasis> SolveGeneralizedEigenproblem(const LaplacianAndMass& lm, const EigensolverOptions& options) {
  // The cancellation points throw from inside the Lanczos iterations (whose operator callbacks return nothing);
  // they end here, with every buffer released on the way.
  try {
    return SolveWithFallbacks(lm, options);
  } catch (const CancelledWork& cancelled) {
    return cancelled.status;
  }
}

namespace {

absl::StatusOr<EigenBasis> SolveWithFallbacks(const LaplacianAndMass& lm, const EigensolverOptions& options) {
  const Eigen::Index n = lm.M.size();
  const int k = options.k;
  if (k <= 0) return absl::InvalidArgumentError(absl::StrFormat("eigenpair count k must be positive, got %d", k));
  if (lm.L.rows() != n || lm.L.cols() != n) {
    return absl::InvalidArgumentError(absl::StrFormat("L is %dx%d but M has %d entries", lm.L.rows(), lm.L.cols(), n));
  }
  if (k > n) {
    return absl::InvalidArgumentError(
        absl::StrFormat("asked for %d eigenpairs of a mesh with only %d vertices", k, n));
  }
  if (!lm.M.allFinite() || (lm.M.array() <= 0).any()) {
    return absl::InvalidArgumentError("mass matrix has non-positive or non-finite entries");
  }
  if (n <= options.dense_threshold || 2 * k + 1 >= n) return SolveDense(lm, k);

  const Eigen::VectorXd sqrt_mass = lm.M.cwiseSqrt();
  double spectrum_scale = 0;
  for (Eigen::Index i = 0; i < n; ++i) spectrum_scale += lm.L.coeff(i, i) / lm.M(i);
  spectrum_scale = std::max(spectrum_scale / n, 1e-300);
  double shift = -options.relative_shift * spectrum_scale;
  std::string slicing_error;
  if (options.slice_size > 0 && k > options.slice_size && n > 8 * k) {
    absl::StatusOr<EigenBasis> sliced = SolveSliced(lm, options, shift);
    if (sliced.ok()) return sliced;
    slicing_error = std::string(sliced.status().message());  // fall back to one shift, below
  } else if (options.block_lanczos) {
    absl::StatusOr<EigenBasis> block = SolveBlock(lm, options, shift);
    if (block.ok()) return block;
    slicing_error = absl::StrCat("block Lanczos: ", block.status().message());  // fall back to Spectra, below
  }
  int ncv = options.krylov_dimension > 0 ? options.krylov_dimension : std::max(2 * k + 1, k + 32);

  std::string last_error;
  for (int attempt = 1; attempt <= 1 + options.max_retries; ++attempt) {
    MESHAE_RETURN_IF_ERROR(CheckCancel(options.cancel));
    ncv = std::min<int>(ncv, static_cast<int>(n));
    Stopwatch watch;
    SparseMatrixD K = lm.L;
    for (Eigen::Index i = 0; i < n; ++i) K.coeffRef(i, i) -= shift * lm.M(i);
    std::unique_ptr<ShiftedSolver> solver;
    if (options.factorization == SparseFactorization::kCholmodSupernodal) {
      solver = std::make_unique<CholmodSolver>();
    } else {
      solver = std::make_unique<EigenLdltSolver>();
    }
    bool factored = false;
    try {
      factored = solver->Factor(K);
    } catch (const std::exception& e) {
      last_error = absl::StrFormat("factorisation threw: %s", e.what());
    }
    const double factor_seconds = watch.Lap();
    if (!factored) {
      if (last_error.empty())
        last_error = absl::StrFormat("L - sigma M with sigma = %g is not numerically positive definite", shift);
      shift *= 10;
      ncv = std::min<int>(static_cast<int>(n), ncv + k / 2);
      continue;
    }
    ShiftInvertOperator op(*solver, sqrt_mass, options.cancel);
    try {
      Spectra::SymEigsShiftSolver<ShiftInvertOperator> eigs(op, k, ncv, shift);
      eigs.init();
      const Eigen::Index converged = eigs.compute(Spectra::SortRule::LargestMagn, options.max_restarts,
                                                  options.tolerance, Spectra::SortRule::SmallestAlge);
      if (eigs.info() == Spectra::CompInfo::Successful) {
        EigenBasis basis;
        basis.values = eigs.eigenvalues();
        basis.vectors = sqrt_mass.cwiseInverse().asDiagonal() * eigs.eigenvectors();
        basis.shift = shift;
        basis.attempts = attempt;
        basis.operator_applications = op.applications();
        basis.factorization_seconds = factor_seconds;
        basis.lanczos_seconds = watch.Lap();
        Finish(basis);
        return basis;
      }
      last_error = absl::StrFormat("Lanczos did not converge (%d of %d pairs) after %d restarts with %d Krylov vectors",
                                   converged, k, options.max_restarts, ncv);
    } catch (const std::exception& e) {
      last_error = absl::StrFormat("Lanczos failed: %s", e.what());
    }
    shift *= 10;
    ncv = std::min<int>(static_cast<int>(n), ncv + k / 2);
  }
  return absl::InternalError(absl::StrFormat(
      "eigensolve of a %d-vertex mesh for k = %d failed after %d attempts; last: %s%s", n, k, 1 + options.max_retries,
      last_error, slicing_error.empty() ? "" : absl::StrCat(" (the fast path failed first: ", slicing_error, ")")));
}

}  // namespace

double OrthonormalityError(const Eigen::MatrixXd& phi, const Eigen::VectorXd& mass) {
  const Eigen::MatrixXd gram = phi.transpose() * mass.asDiagonal() * phi;
  return (gram - Eigen::MatrixXd::Identity(gram.rows(), gram.cols())).cwiseAbs().maxCoeff();
}

}  // namespace meshae
