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
#include "core/common/timer.h"
#include "core/spectral/eigensolver_block.h"
#include "core/spectral/eigensolver_ldlt.h"

namespace meshae {
namespace {

// Abstracts the sparse factorisation so Spectra's operator does not care which library solves.
class ShiftedSolver {
 public:
  virtual ~ShiftedSolver() = default;
  // Factors K; false when K is not (numerically) positive definite.
  virtual bool Factor(const SparseMatrixD& K) = 0;
  virtual void Solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const = 0;
};

class CholmodSolver final : public ShiftedSolver {
 public:
  bool Factor(const SparseMatrixD& K) override {
    solver_.compute(K);
    return solver_.info() == Eigen::Success;
  }
  void Solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const override { x = solver_.solve(b); }

 private:
  Eigen::CholmodSupernodalLLT<SparseMatrixD, Eigen::Lower> solver_;
};

class EigenLdltSolver final : public ShiftedSolver {
 public:
  bool Factor(const SparseMatrixD& K) override {
    solver_.compute(K);
    if (solver_.info() != Eigen::Success) return false;
    return (solver_.vectorD().array() > 0).all();  // LDLT succeeds on indefinite matrices too
  }
  void Solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const override { x = solver_.solve(b); }

 private:
  Eigen::SimplicialLDLT<SparseMatrixD, Eigen::Lower, Eigen::AMDOrdering<int>> solver_;
};

// Spectra operator y = (A - sigma I)^-1 x with A = D^-1/2 L D^-1/2, i.e. y = D^1/2 K^-1 D^1/2 x.
class ShiftInvertOperator {
 public:
  using Scalar = double;
  ShiftInvertOperator(const ShiftedSolver& solver, const Eigen::VectorXd& sqrt_mass)
      : solver_(solver), sqrt_mass_(sqrt_mass), b_(sqrt_mass.size()), x_(sqrt_mass.size()) {}
  Eigen::Index rows() const { return sqrt_mass_.size(); }
  Eigen::Index cols() const { return sqrt_mass_.size(); }
  void set_shift(double) {}  // the shift is baked into the factorisation
  void perform_op(const double* x_in, double* y_out) const {
    const Eigen::Index n = rows();
    b_ = Eigen::Map<const Eigen::VectorXd>(x_in, n).cwiseProduct(sqrt_mass_);
    solver_.Solve(b_, x_);
    Eigen::Map<Eigen::VectorXd>(y_out, n) = x_.cwiseProduct(sqrt_mass_);
    ++applications_;
  }
  int64_t applications() const { return applications_; }

 private:
  const ShiftedSolver& solver_;
  const Eigen::VectorXd& sqrt_mass_;
  mutable Eigen::VectorXd b_, x_;
  mutable int64_t applications_ = 0;
};

void FixSigns(Eigen::MatrixXd& vectors) {
  for (Eigen::Index c = 0; c < vectors.cols(); ++c) {
    Eigen::Index arg;
    vectors.col(c).cwiseAbs().maxCoeff(&arg);
    if (vectors(arg, c) < 0) vectors.col(c) *= -1.0;
  }
}

void Finish(EigenBasis& basis) {
  // Spectra returns largest-magnitude-first for the shift-inverted operator; sort explicitly.
  const Eigen::Index k = basis.values.size();
  std::vector<Eigen::Index> order(k);
  for (Eigen::Index i = 0; i < k; ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](Eigen::Index a, Eigen::Index b) { return basis.values(a) < basis.values(b); });
  Eigen::VectorXd values(k);
  Eigen::MatrixXd vectors(basis.vectors.rows(), k);
  for (Eigen::Index i = 0; i < k; ++i) {
    values(i) = basis.values(order[i]);
    vectors.col(i) = basis.vectors.col(order[i]);
  }
  if (k > 0) values(0) = std::max(values(0), 0.0);
  basis.values = std::move(values);
  basis.vectors = std::move(vectors);
  FixSigns(basis.vectors);
}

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


// One LDL^T factorisation of L - sigma M, with the inertia it reveals.
struct ShiftFactor {
  double sigma = 0;
  Eigen::SimplicialLDLT<SparseMatrixD, Eigen::Lower, Eigen::AMDOrdering<int>> ldlt;
  int64_t below = 0;  // eigenvalues < sigma (negative pivots; Sylvester's law of inertia)
  bool ok = false;
};

void FactorAt(const LaplacianAndMass& lm, double sigma, ShiftFactor& out) {
  SparseMatrixD K = lm.L;
  for (Eigen::Index i = 0; i < K.rows(); ++i) K.coeffRef(i, i) -= sigma * lm.M(i);
  out.sigma = sigma;
  out.ldlt.compute(K);
  out.ok = out.ldlt.info() == Eigen::Success;
  if (!out.ok) return;
  const Eigen::VectorXd d = out.ldlt.vectorD();
  // A (near-)zero pivot means sigma sits on an eigenvalue of a leading block: the solve would be useless.
  const double tiny = 1e-13 * d.cwiseAbs().maxCoeff();
  out.ok = d.allFinite() && (d.cwiseAbs().array() > tiny).all();
  out.below = (d.array() < 0).count();
}

class LdltSolver final : public ShiftedSolver {
 public:
  explicit LdltSolver(const ShiftFactor& f) : f_(f) {}
  bool Factor(const SparseMatrixD&) override { return f_.ok; }
  void Solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const override { x = f_.ldlt.solve(b); }

 private:
  const ShiftFactor& f_;
};

struct SliceResult {
  Eigen::VectorXd values;   // eigenvalues in [sigma_j, sigma_j+1), ascending
  Eigen::MatrixXd vectors;  // psi space (Euclidean-orthonormal)
  int64_t applications = 0;
  std::string error;        // empty on success
};

// Eigenpairs in [lo.sigma, hi) just above lo.sigma: `wanted` of them (the slice's count, or fewer when only the
// lowest part of the slice is needed).
void SolveSlice(const ShiftFactor& lo, double hi, int64_t wanted, const Eigen::VectorXd& sqrt_mass,
                const EigensolverOptions& options, SliceResult& out) {
  const Eigen::Index n = sqrt_mass.size();
  LdltSolver solver(lo);
  int64_t guard = std::max<int64_t>(3, wanted / 6);
  for (int attempt = 0; attempt <= options.max_retries; ++attempt, guard *= 2) {
    const Eigen::Index nev = std::min<Eigen::Index>(wanted + guard, n - 2);
    const Eigen::Index ncv = std::min<Eigen::Index>(n, std::max<Eigen::Index>(2 * nev + 1, nev + 24));
    ShiftInvertOperator op(solver, sqrt_mass);
    try {
      Spectra::SymEigsShiftSolver<ShiftInvertOperator> eigs(op, nev, ncv, lo.sigma);
      eigs.init();
      eigs.compute(Spectra::SortRule::LargestAlge, options.max_restarts, options.tolerance,
                   Spectra::SortRule::SmallestAlge);
      out.applications += op.applications();
      if (eigs.info() != Spectra::CompInfo::Successful) {
        out.error = absl::StrFormat("slice at sigma = %g: Lanczos did not converge (%d pairs, %d vectors)",
                                    lo.sigma, nev, ncv);
        continue;
      }
      const Eigen::VectorXd values = eigs.eigenvalues();
      const Eigen::MatrixXd vectors = eigs.eigenvectors();
      std::vector<Eigen::Index> keep;
      for (Eigen::Index i = 0; i < values.size(); ++i)
        if (values(i) >= lo.sigma && values(i) < hi) keep.push_back(i);
      std::sort(keep.begin(), keep.end(), [&](Eigen::Index a, Eigen::Index b) { return values(a) < values(b); });
      if (static_cast<int64_t>(keep.size()) < wanted) {
        out.error = absl::StrFormat("slice [%g, %g): found %d of the %d eigenvalues its inertia count promises",
                                    lo.sigma, hi, keep.size(), wanted);
        continue;
      }
      keep.resize(wanted);
      out.values.resize(wanted);
      out.vectors.resize(n, wanted);
      for (int64_t i = 0; i < wanted; ++i) {
        out.values(i) = values(keep[i]);
        out.vectors.col(i) = vectors.col(keep[i]);
      }
      out.error.clear();
      return;
    } catch (const std::exception& e) {
      out.error = absl::StrFormat("slice at sigma = %g: %s", lo.sigma, e.what());
    }
  }
}

// Re-orthonormalises psi and diagonalises A on its span (Rayleigh-Ritz). Needed only where slices meet at
// nearly equal eigenvalues, whose vectors from different runs are orthogonal only up to tolerance / gap.
void RayleighRitz(const LaplacianAndMass& lm, const Eigen::VectorXd& sqrt_mass, Eigen::MatrixXd& psi,
                  Eigen::VectorXd& values) {
  const Eigen::MatrixXd gram = psi.transpose() * psi;
  Eigen::LLT<Eigen::MatrixXd> llt(gram);
  if (llt.info() != Eigen::Success) return;
  // psi <- psi R^-1 with gram = R^T R.
  psi = llt.matrixU().solve<Eigen::OnTheRight>(psi);
  const Eigen::MatrixXd phi = sqrt_mass.cwiseInverse().asDiagonal() * psi;
  const Eigen::MatrixXd h = phi.transpose() * (lm.L * phi);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (h + h.transpose()));
  psi = psi * es.eigenvectors();
  values = es.eigenvalues();
}

absl::StatusOr<EigenBasis> SolveSliced(const LaplacianAndMass& lm, const EigensolverOptions& options, double low_shift) {
  const Eigen::Index n = lm.M.size();
  const int k = options.k;
  const int num_slices = std::max(2, (k + options.slice_size - 1) / options.slice_size);
  Stopwatch watch;

  // Upper end: Weyl's law for surfaces, lambda_n ~ 4 pi n / area, with a margin, then checked by inertia.
  const double area = lm.M.sum();
  double upper = 1.25 * 4.0 * M_PI * (k + 1) / area;
  ShiftFactor top;
  for (int tries = 0; tries < 12; ++tries) {
    FactorAt(lm, upper, top);
    if (!top.ok) {
      upper *= 1.0 + 1e-6;
      continue;
    }
    if (top.below >= k) break;
    upper *= std::max(1.3, 1.15 * k / std::max<double>(1, top.below));
  }
  if (!top.ok || top.below < k) {
    return absl::InternalError(absl::StrFormat("could not bracket the %d smallest eigenvalues (upper %g holds %d)",
                                               k, upper, top.below));
  }

  std::vector<ShiftFactor> factors(num_slices);
  std::vector<double> sigmas(num_slices);
  sigmas[0] = low_shift;
  for (int j = 1; j < num_slices; ++j) sigmas[j] = upper * j / num_slices;
  auto run_parallel = [&](auto&& body, int count) {
    const int threads = std::max(1, std::min(options.threads, count));
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) {
      pool.emplace_back([&, t] {
        for (int j = t; j < count; j += threads) body(j);
      });
    }
    for (auto& th : pool) th.join();
  };
  run_parallel([&](int j) {
    FactorAt(lm, sigmas[j], factors[j]);
    for (int tries = 0; tries < 3 && !factors[j].ok; ++tries) FactorAt(lm, sigmas[j] * (1 + 1e-6) + 1e-12, factors[j]);
  }, num_slices);
  for (int j = 0; j < num_slices; ++j) {
    if (!factors[j].ok) return absl::InternalError(absl::StrFormat("factorisation at sigma = %g failed", sigmas[j]));
    if (j == 0 && factors[0].below != 0) return absl::InternalError("L - sigma M is indefinite at a negative shift");
  }
  const double factor_seconds = watch.Lap();

  std::vector<SliceResult> results(num_slices);
  const Eigen::VectorXd sqrt_mass = lm.M.cwiseSqrt();
  run_parallel([&](int j) {
    const int64_t below = factors[j].below;
    const int64_t next = j + 1 < num_slices ? factors[j + 1].below : top.below;
    const double hi = j + 1 < num_slices ? factors[j + 1].sigma : top.sigma;
    const int64_t wanted = std::min<int64_t>(next, k) - below;
    if (wanted <= 0) return;
    if (next < below) {
      results[j].error = "inertia counts are not monotone";
      return;
    }
    SolveSlice(factors[j], hi, wanted, sqrt_mass, options, results[j]);
  }, num_slices);

  EigenBasis basis;
  basis.values.resize(k);
  Eigen::MatrixXd psi(n, k);
  int64_t filled = 0;
  for (int j = 0; j < num_slices; ++j) {
    if (!results[j].error.empty()) return absl::InternalError(results[j].error);
    basis.operator_applications += results[j].applications;
    const int64_t m = results[j].values.size();
    if (m == 0) continue;  // slice above the k-th eigenvalue
    basis.values.segment(filled, m) = results[j].values;
    psi.middleCols(filled, m) = results[j].vectors;
    filled += m;
  }
  if (filled != k) return absl::InternalError(absl::StrFormat("slices found %d of %d eigenpairs", filled, k));
  const double gram_error = (psi.transpose() * psi - Eigen::MatrixXd::Identity(k, k)).cwiseAbs().maxCoeff();
  if (gram_error > 1e-10) RayleighRitz(lm, sqrt_mass, psi, basis.values);
  basis.vectors = sqrt_mass.cwiseInverse().asDiagonal() * psi;
  basis.shift = low_shift;
  basis.slices = num_slices;
  basis.count_verified = true;
  basis.factorization_seconds = factor_seconds;
  basis.lanczos_seconds = watch.Lap();
  basis.attempts = 1;
  Finish(basis);
  return basis;
}

// Block size, basis size and restart size of the block method: measured on FAUST (5k vertices) and the elephant
// (15k) for k = 128, see eigensolver.h.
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

}  // namespace

absl::StatusOr<EigenBasis> SolveGeneralizedEigenproblem(const LaplacianAndMass& lm, const EigensolverOptions& options) {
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
    ShiftInvertOperator op(*solver, sqrt_mass);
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

double OrthonormalityError(const Eigen::MatrixXd& phi, const Eigen::VectorXd& mass) {
  const Eigen::MatrixXd gram = phi.transpose() * mass.asDiagonal() * phi;
  return (gram - Eigen::MatrixXd::Identity(gram.rows(), gram.cols())).cwiseAbs().maxCoeff();
}

}  // namespace meshae
