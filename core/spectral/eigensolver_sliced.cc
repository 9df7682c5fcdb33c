#include "core/spectral/eigensolver_sliced.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/SparseCholesky>
#include <Spectra/SymEigsShiftSolver.h>

#include "absl/strings/str_format.h"
#include "core/common/timer.h"
#include "core/spectral/eigensolver_internal.h"

namespace meshae::eigensolver_internal {
namespace {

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

}  // namespace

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

}  // namespace meshae::eigensolver_internal
