#include "core/spectral/eigensolver_ldlt.h"

#include <algorithm>
#include <cmath>
#include <thread>
#include <vector>

#include <cholmod.h>

namespace meshae {
namespace {

// Right-hand sides per pass over the factor, at most. 16 doubles per vertex keep the working rows in registers
// and the #V by 16 workspace (2 MB at 15k vertices) in cache; narrower blocks use a narrower pass.
constexpr int kChunk = 16;

}  // namespace

struct SparseLdlt::Impl {
  cholmod_common common;
  cholmod_factor* factor = nullptr;
  // The factor P K P^T = L D L^T, copied into plain arrays: strictly lower part of L by columns, 1 / D, P.
  int n = 0;
  std::vector<int> perm, colptr, rowidx;
  std::vector<double> lower, inv_diag;

  Impl() {
    cholmod_start(&common);
    common.print = 0;
    common.nmethods = 1;
    common.method[0].ordering = CHOLMOD_AMD;
    common.postorder = 1;
    common.supernodal = CHOLMOD_SIMPLICIAL;
    common.final_ll = 0;  // keep LDL^T: no square roots, indefinite matrices allowed
  }
  ~Impl() {
    if (factor != nullptr) cholmod_free_factor(&factor, &common);
    cholmod_finish(&common);
  }

  // One chunk (w <= kChunk columns of X, from column c0) through P^T L^-T D^-1 L^-1 P.
  template <int kChunk>
  void SolveChunk(double* X, Eigen::Index ldx, Eigen::Index c0, int w, std::vector<double>& y) const {
    y.assign(static_cast<size_t>(n) * kChunk, 0.0);
    for (int k = 0; k < n; ++k) {
      const double* src = X + perm[k] + c0 * ldx;
      double* dst = &y[static_cast<size_t>(k) * kChunk];
      for (int c = 0; c < w; ++c) dst[c] = src[c * ldx];
    }
    double* Y = y.data();
    for (int j = 0; j < n; ++j) {  // L z = P b
      double t[kChunk];
      const double* yj = Y + static_cast<size_t>(j) * kChunk;
      for (int c = 0; c < kChunk; ++c) t[c] = yj[c];
      for (int p = colptr[j]; p < colptr[j + 1]; ++p) {
        const double l = lower[p];
        double* yi = Y + static_cast<size_t>(rowidx[p]) * kChunk;
        for (int c = 0; c < kChunk; ++c) yi[c] -= l * t[c];
      }
    }
    for (int j = n - 1; j >= 0; --j) {  // L^T x = D^-1 z
      double t[kChunk];
      double* yj = Y + static_cast<size_t>(j) * kChunk;
      for (int c = 0; c < kChunk; ++c) t[c] = yj[c] * inv_diag[j];
      for (int p = colptr[j]; p < colptr[j + 1]; ++p) {
        const double l = lower[p];
        const double* yi = Y + static_cast<size_t>(rowidx[p]) * kChunk;
        for (int c = 0; c < kChunk; ++c) t[c] -= l * yi[c];
      }
      for (int c = 0; c < kChunk; ++c) yj[c] = t[c];
    }
    for (int k = 0; k < n; ++k) {
      double* dst = X + perm[k] + c0 * ldx;
      const double* src = &y[static_cast<size_t>(k) * kChunk];
      for (int c = 0; c < w; ++c) dst[c * ldx] = src[c];
    }
  }
};

SparseLdlt::SparseLdlt() : impl_(std::make_unique<Impl>()) {}
SparseLdlt::~SparseLdlt() = default;

int64_t SparseLdlt::factor_nonzeros() const { return static_cast<int64_t>(impl_->lower.size()) + impl_->n; }

bool SparseLdlt::Factor(const SparseMatrixD& K) {
  Impl& f = *impl_;
  negative_pivots_ = 0;
  if (K.rows() != K.cols() || K.rows() == 0) return false;
  SparseMatrixD compressed;
  const SparseMatrixD* A = &K;
  if (!K.isCompressed()) {
    compressed = K;
    compressed.makeCompressed();
    A = &compressed;
  }
  cholmod_sparse view{};
  view.nrow = view.ncol = static_cast<size_t>(A->rows());
  view.nzmax = static_cast<size_t>(A->nonZeros());
  view.p = const_cast<int*>(A->outerIndexPtr());
  view.i = const_cast<int*>(A->innerIndexPtr());
  view.x = const_cast<double*>(A->valuePtr());
  view.stype = -1;  // symmetric, lower triangle used
  view.itype = CHOLMOD_INT;
  view.xtype = CHOLMOD_REAL;
  view.dtype = CHOLMOD_DOUBLE;
  view.sorted = 1;
  view.packed = 1;
  if (f.factor != nullptr && f.n != A->rows()) cholmod_free_factor(&f.factor, &f.common);
  if (f.factor == nullptr) {
    f.factor = cholmod_analyze(&view, &f.common);
    if (f.factor == nullptr) return false;
  }
  f.n = static_cast<int>(A->rows());
  if (!cholmod_factorize(&view, f.factor, &f.common) || f.common.status != CHOLMOD_OK ||
      f.factor->minor < f.factor->n || f.factor->is_super || f.factor->is_ll) {
    return false;
  }
  const int n = f.n;
  const int* p = static_cast<const int*>(f.factor->p);
  const int* i = static_cast<const int*>(f.factor->i);
  const int* nz = static_cast<const int*>(f.factor->nz);
  const double* x = static_cast<const double*>(f.factor->x);
  const int* perm = static_cast<const int*>(f.factor->Perm);
  f.perm.assign(perm, perm + n);
  f.colptr.assign(n + 1, 0);
  for (int j = 0; j < n; ++j) f.colptr[j + 1] = f.colptr[j] + nz[j] - 1;  // the diagonal (D) comes first
  f.rowidx.resize(f.colptr[n]);
  f.lower.resize(f.colptr[n]);
  f.inv_diag.resize(n);
  double max_pivot = 0;
  for (int j = 0; j < n; ++j) max_pivot = std::max(max_pivot, std::abs(x[p[j]]));
  // A (near-)zero pivot means the shift sits on an eigenvalue of a leading block: the solves would be useless.
  const double tiny = 1e-13 * max_pivot;
  for (int j = 0; j < n; ++j) {
    const double d = x[p[j]];
    if (!std::isfinite(d) || !(std::abs(d) > tiny)) return false;
    if (d < 0) ++negative_pivots_;
    f.inv_diag[j] = 1.0 / d;
    std::copy(i + p[j] + 1, i + p[j] + nz[j], f.rowidx.begin() + f.colptr[j]);
    std::copy(x + p[j] + 1, x + p[j] + nz[j], f.lower.begin() + f.colptr[j]);
  }
  return true;
}

void SparseLdlt::Solve(Eigen::Ref<Eigen::MatrixXd> X, int threads) const {
  const Impl& f = *impl_;
  const Eigen::Index cols = X.cols();
  const int width = cols <= 4 ? 4 : cols <= 8 ? 8 : kChunk;
  const int chunks = static_cast<int>((cols + width - 1) / width);
  auto work = [&](int first, int step) {
    std::vector<double> y;
    for (int c = first; c < chunks; c += step) {
      const Eigen::Index c0 = static_cast<Eigen::Index>(c) * width;
      const int w = static_cast<int>(std::min<Eigen::Index>(width, cols - c0));
      if (width == 4) {
        f.SolveChunk<4>(X.data(), X.outerStride(), c0, w, y);
      } else if (width == 8) {
        f.SolveChunk<8>(X.data(), X.outerStride(), c0, w, y);
      } else {
        f.SolveChunk<kChunk>(X.data(), X.outerStride(), c0, w, y);
      }
    }
  };
  const int t = std::max(1, std::min(threads, chunks));
  if (t == 1) {
    work(0, 1);
    return;
  }
  std::vector<std::thread> pool;
  for (int i = 1; i < t; ++i) pool.emplace_back(work, i, t);
  work(0, t);
  for (auto& th : pool) th.join();
}

}  // namespace meshae
