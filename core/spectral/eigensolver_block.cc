#include "core/spectral/eigensolver_block.h"

#include <dlfcn.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "absl/strings/str_format.h"
#include "core/spectral/eigensolver_gemm.h"

// Fortran LAPACK (gfortran calling convention: hidden string lengths at the end).
extern "C" {
void dgeqrf_(const int* m, const int* n, double* a, const int* lda, double* tau, double* work, const int* lwork,
             int* info);
void dorgqr_(const int* m, const int* n, const int* k, double* a, const int* lda, const double* tau, double* work,
             const int* lwork, int* info);
void dsyevr_(const char* jobz, const char* range, const char* uplo, const int* n, double* a, const int* lda,
             const double* vl, const double* vu, const int* il, const int* iu, const double* abstol, int* m,
             double* w, double* z, const int* ldz, int* isuppz, double* work, const int* lwork, int* iwork,
             const int* liwork, int* info, size_t, size_t, size_t);
}

namespace meshae {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using ConstRef = Eigen::Ref<const MatrixXd>;
using Ref = Eigen::Ref<MatrixXd>;

// W = Q R in place (W becomes Q). Householder QR: Q is orthonormal whatever the conditioning of W.
void HouseholderQr(Ref W, MatrixXd& R) {
  const int m = static_cast<int>(W.rows()), n = static_cast<int>(W.cols()), lda = static_cast<int>(W.outerStride());
  std::vector<double> tau(n);
  int info = 0, lwork = -1;
  double query = 0;
  dgeqrf_(&m, &n, W.data(), &lda, tau.data(), &query, &lwork, &info);
  lwork = std::max(1, static_cast<int>(query));
  std::vector<double> work(lwork);
  dgeqrf_(&m, &n, W.data(), &lda, tau.data(), work.data(), &lwork, &info);
  R = W.topRows(n).triangularView<Eigen::Upper>();
  lwork = -1;
  dorgqr_(&m, &n, &n, W.data(), &lda, tau.data(), &query, &lwork, &info);
  lwork = std::max(1, static_cast<int>(query));
  work.resize(lwork);
  dorgqr_(&m, &n, &n, W.data(), &lda, tau.data(), work.data(), &lwork, &info);
}

// The `count` largest eigenpairs of the symmetric p by p matrix whose lower triangle is T: values descending.
bool LargestEigenpairs(const MatrixXd& T, int count, VectorXd& values, MatrixXd& vectors) {
  const int p = static_cast<int>(T.rows());
  MatrixXd a = T;
  const int il = p - count + 1, iu = p;
  const double vl = 0, vu = 0, abstol = 0;
  int found = 0, info = 0, lwork = -1, liwork = -1, iquery = 0;
  double query = 0;
  VectorXd w(p);
  MatrixXd z(p, count);
  std::vector<int> isuppz(2 * count);
  dsyevr_("V", "I", "L", &p, a.data(), &p, &vl, &vu, &il, &iu, &abstol, &found, w.data(), z.data(), &p,
          isuppz.data(), &query, &lwork, &iquery, &liwork, &info, 1, 1, 1);
  lwork = std::max(1, static_cast<int>(query));
  liwork = std::max(1, iquery);
  std::vector<double> work(lwork);
  std::vector<int> iwork(liwork);
  dsyevr_("V", "I", "L", &p, a.data(), &p, &vl, &vu, &il, &iu, &abstol, &found, w.data(), z.data(), &p,
          isuppz.data(), work.data(), &lwork, iwork.data(), &liwork, &info, 1, 1, 1);
  if (info != 0 || found != count) return false;
  values = w.head(count).reverse();
  vectors = z.rowwise().reverse();
  return values.allFinite() && vectors.allFinite();
}

void FillRandom(Ref X, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  for (Index c = 0; c < X.cols(); ++c)
    for (Index r = 0; r < X.rows(); ++r) X(r, c) = uniform(rng);
}

// Orthogonalises W against the orthonormal `basis` and orthonormalises it: W_in = basis C + Q R on return, with W
// holding Q. For a symmetric operator, W = Op V_j is orthogonal in exact arithmetic to every block but the last
// two (and, right after a thick restart, the kept Ritz vectors), so the bulk is removed by a cheap local
// Gram-Schmidt against the trailing `local` columns (twice), and one pass against the whole basis corrects the
// rounding errors. A second whole pass runs only when that pass removed a large part of some column (the
// Daniel-Gragg-Kaufman-Stewart criterion, eta = 1/sqrt 2): after a restart, or when orthogonality was really lost.
// The whole-basis passes are the memory-bound part of the method, so this halves its dominant cost.
void OrthonormalizeAgainst(const ConstRef& basis, Ref W, Index local, MatrixXd& C, MatrixXd& R, std::mt19937_64& rng,
                           int threads) {
  const Index q = basis.cols(), b = W.cols();
  C.setZero(q, b);
  MatrixXd D(q, b);
  local = std::min(local, q);
  if (local > 0 && local < q) {
    const auto tail = basis.rightCols(local);
    for (int pass = 0; pass < 2; ++pass) {
      const MatrixXd Dl = tail.transpose() * W;
      W.noalias() -= tail * Dl;
      C.bottomRows(local) += Dl;
    }
  }
  for (int pass = 0; pass < 2; ++pass) {
    const VectorXd before = W.colwise().norm().transpose();
    GemmTN(basis, W, D, threads);
    GemmNN(-1.0, basis, D, 1.0, W, threads);
    C += D;
    const VectorXd after = W.colwise().norm().transpose();
    if ((after.array() >= 0.7071067811865476 * before.array()).all()) break;
  }
  HouseholderQr(W, R);
  const VectorXd diag = R.diagonal().cwiseAbs();
  const double largest = diag.maxCoeff();
  if (diag.minCoeff() >= 1e-8 * largest && largest > 0) return;
  // Nearly dependent block (converged directions, or an invariant subspace): Q's columns for the tiny pivots are
  // rounding noise and need one more orthogonalisation; exactly dependent ones are replaced by random vectors.
  for (Index i = 0; i < b; ++i) {
    if (!(diag(i) >= 1e-14 * largest)) {
      FillRandom(W.col(i), rng);
      R.row(i).setZero();
    }
  }
  for (int pass = 0; pass < 2; ++pass) {
    GemmTN(basis, W, D, threads);
    GemmNN(-1.0, basis, D, 1.0, W, threads);
    C += D * R;
  }
  MatrixXd R2;
  HouseholderQr(W, R2);
  R = R2 * R;
}

}  // namespace

absl::StatusOr<BlockLanczosResult> BlockLanczos(Index n, const std::function<void(Ref)>& apply,
                                                const BlockLanczosOptions& options) {
  const int b = options.block_size, m = options.basis_size, s = options.keep, nev = options.nev;
  if (b < 1 || nev < 1 || s < nev || m < s + b || m + b > n) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "block Lanczos: bad sizes (n %d, nev %d, block %d, keep %d, basis %d)", n, nev, b, s, m));
  }
  std::mt19937_64 rng(options.seed);
  MatrixXd V(n, m + b);        // basis, then the next block
  MatrixXd H = MatrixXd::Zero(m + b, m);  // V^T Op V (lower triangle) and, below row p, the coupling to the next block
  MatrixXd C, R;
  BlockLanczosResult result;
  {
    FillRandom(V.leftCols(b), rng);
    MatrixXd R0;
    HouseholderQr(V.leftCols(b), R0);
  }
  int p = 0;  // columns of V whose images are in H
  VectorXd theta, residual;
  MatrixXd Z;
  for (int restart = 0;; ++restart) {
    while (p + b <= m) {
      MatrixXd W = V.middleCols(p, b);
      apply(W);
      result.applications += b;
      OrthonormalizeAgainst(V.leftCols(p + b), W, 2 * b, C, R, rng, options.threads);
      H.block(0, p, p + b, b) = C;
      V.middleCols(p + b, b) = W;
      H.block(p + b, p, b, b) = R;
      p += b;
    }
    // Rayleigh-Ritz: Op V_p = V_p T + V_next R_last e_last^T, so the residual of (theta, V_p z) is ||R_last z_last||.
    if (!LargestEigenpairs(H.topLeftCorner(p, p), s, theta, Z)) {
      return absl::InternalError(absl::StrFormat("block Lanczos: dense eigensolve of order %d failed", p));
    }
    const MatrixXd coupling = H.block(p, p - b, b, b) * Z.bottomRows(b);  // b by s
    residual = coupling.colwise().norm().transpose();
    int converged = 0;
    while (converged < s && residual(converged) <= options.tolerance * std::abs(theta(converged))) ++converged;
    const bool done = converged >= nev;
    MatrixXd Y(n, s);
    GemmNN(1.0, V.leftCols(p), Z, 0.0, Y, options.threads);
    if (done || restart >= options.max_restarts) {
      result.theta = theta;
      result.residual = residual;
      result.vectors = std::move(Y);
      result.converged = converged;
      result.restarts = restart;
      if (!done) {
        return absl::InternalError(absl::StrFormat(
            "block Lanczos did not converge: %d of %d pairs after %d restarts (block %d, basis %d)", converged, nev,
            restart, b, m));
      }
      return result;
    }
    // Thick restart: keep the s leading Ritz vectors and the next block.
    V.middleCols(s, b) = MatrixXd(V.middleCols(p, b));
    V.leftCols(s) = Y;
    H.setZero();
    H.topLeftCorner(s, s).diagonal() = theta;
    H.block(s, 0, b, s) = coupling;
    p = s;
  }
}

ScopedBlasThreads::ScopedBlasThreads(int threads) {
  using Get = int (*)();
  using Set = void (*)(int);
  auto get = reinterpret_cast<Get>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  auto set = reinterpret_cast<Set>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
  if (get == nullptr || set == nullptr || threads < 1) return;
  previous_ = get();
  if (previous_ != threads) set(threads);
}

ScopedBlasThreads::~ScopedBlasThreads() {
  if (previous_ < 1) return;
  auto set = reinterpret_cast<void (*)(int)>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
  if (set != nullptr) set(previous_);
}

}  // namespace meshae
