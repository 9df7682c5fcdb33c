#include "core/spectral/eigensolver_gemm.h"

#include <immintrin.h>

#include <algorithm>
#include <atomic>
#include <thread>
#include <vector>

extern "C" void dgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k,
                       const double* alpha, const double* a, const int* lda, const double* b, const int* ldb,
                       const double* beta, double* c, const int* ldc, size_t, size_t);

namespace meshae {
namespace {

using Eigen::Index;

std::atomic<bool> force_blas{false};

bool HaveAvx512() {
  static const bool have = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx512f") != 0;
  }();
  return have;
}

// Runs body(t) for t in [0, threads), on threads - 1 extra threads and the caller.
template <typename Body>
void Parallel(int threads, const Body& body) {
  if (threads <= 1) {
    body(0);
    return;
  }
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back([&body, t] { body(t); });
  body(0);
  for (auto& th : pool) th.join();
}

// C(i0:i1, :) = A(:, i0:i1)^T B. Tiles of 4 x 4 dot products over the long dimension, 8 rows per step; partial
// tiles repeat their last column and store only the valid part.
__attribute__((target("avx512f,fma"))) void TnAvx512(Index n, Index i0, Index i1, Index b, const double* A,
                                                     Index lda, const double* B, Index ldb, double* C, Index ldc) {
  const __mmask8 tail = static_cast<__mmask8>((1u << (n % 8)) - 1);
  const Index full = n - n % 8;
  for (Index i = i0; i < i1; i += 4) {
    const double* a[4];
    for (int u = 0; u < 4; ++u) a[u] = A + std::min(i + u, i1 - 1) * lda;
    for (Index j = 0; j < b; j += 4) {
      const double* x[4];
      for (int v = 0; v < 4; ++v) x[v] = B + std::min(j + v, b - 1) * ldb;
      __m512d acc[4][4];
#pragma GCC unroll 4
      for (int u = 0; u < 4; ++u)
#pragma GCC unroll 4
        for (int v = 0; v < 4; ++v) acc[u][v] = _mm512_setzero_pd();
      for (Index r = 0; r < full; r += 8) {
        __m512d av[4], xv[4];
#pragma GCC unroll 4
        for (int u = 0; u < 4; ++u) av[u] = _mm512_loadu_pd(a[u] + r);
#pragma GCC unroll 4
        for (int v = 0; v < 4; ++v) xv[v] = _mm512_loadu_pd(x[v] + r);
#pragma GCC unroll 4
        for (int u = 0; u < 4; ++u)
#pragma GCC unroll 4
          for (int v = 0; v < 4; ++v) acc[u][v] = _mm512_fmadd_pd(av[u], xv[v], acc[u][v]);
      }
      if (tail != 0) {
        __m512d av[4], xv[4];
#pragma GCC unroll 4
        for (int u = 0; u < 4; ++u) av[u] = _mm512_maskz_loadu_pd(tail, a[u] + full);
#pragma GCC unroll 4
        for (int v = 0; v < 4; ++v) xv[v] = _mm512_maskz_loadu_pd(tail, x[v] + full);
#pragma GCC unroll 4
        for (int u = 0; u < 4; ++u)
#pragma GCC unroll 4
          for (int v = 0; v < 4; ++v) acc[u][v] = _mm512_fmadd_pd(av[u], xv[v], acc[u][v]);
      }
      const Index nu = std::min<Index>(4, i1 - i), nv = std::min<Index>(4, b - j);
      for (Index u = 0; u < nu; ++u)
        for (Index v = 0; v < nv; ++v) C[(i + u) + (j + v) * ldc] = _mm512_reduce_add_pd(acc[u][v]);
    }
  }
}

// C(r0:r1, :) = alpha A(r0:r1, :) B + beta C(r0:r1, :). Panels of 256 rows (the A panel stays in cache across
// the column blocks), tiles of 32 rows x 4 columns of C, rank-1 updates over the p columns of A.
__attribute__((target("avx512f,fma"))) void NnAvx512(Index r0, Index r1, Index p, Index b, double alpha,
                                                     const double* A, Index lda, const double* B, Index ldb,
                                                     double beta, double* C, Index ldc) {
  constexpr Index kPanel = 256;
  const __m512d valpha = _mm512_set1_pd(alpha), vbeta = _mm512_set1_pd(beta);
  for (Index panel = r0; panel < r1; panel += kPanel) {
    const Index panel_end = std::min(r1, panel + kPanel);
    for (Index j = 0; j < b; j += 4) {
      const double* x[4];
      for (int v = 0; v < 4; ++v) x[v] = B + std::min(j + v, b - 1) * ldb;
      const Index nv = std::min<Index>(4, b - j);
      for (Index r = panel; r < panel_end; r += 32) {
        const Index rows = std::min<Index>(32, panel_end - r);
        __mmask8 mask[4];
        for (int u = 0; u < 4; ++u) {
          const Index left = rows - 8 * u;
          mask[u] = static_cast<__mmask8>(left >= 8 ? 0xFF : left <= 0 ? 0 : (1u << left) - 1);
        }
        __m512d acc[4][4];
#pragma GCC unroll 4
        for (int u = 0; u < 4; ++u)
#pragma GCC unroll 4
          for (int v = 0; v < 4; ++v) acc[u][v] = _mm512_setzero_pd();
        const double* ak = A + r;
        for (Index k = 0; k < p; ++k, ak += lda) {
          __m512d a[4];
#pragma GCC unroll 4
          for (int u = 0; u < 4; ++u) a[u] = _mm512_maskz_loadu_pd(mask[u], ak + 8 * u);
#pragma GCC unroll 4
          for (int v = 0; v < 4; ++v) {
            const __m512d xv = _mm512_set1_pd(x[v][k]);
#pragma GCC unroll 4
            for (int u = 0; u < 4; ++u) acc[u][v] = _mm512_fmadd_pd(a[u], xv, acc[u][v]);
          }
        }
        for (Index v = 0; v < nv; ++v) {
          double* c = C + (j + v) * ldc + r;
          for (int u = 0; u < 4; ++u) {
            if (mask[u] == 0) continue;
            __m512d out = _mm512_mul_pd(valpha, acc[u][v]);
            // beta = 0 must not read C (it may hold garbage, NaN included).
            if (beta != 0) out = _mm512_fmadd_pd(vbeta, _mm512_maskz_loadu_pd(mask[u], c + 8 * u), out);
            _mm512_mask_storeu_pd(c + 8 * u, mask[u], out);
          }
        }
      }
    }
  }
}

void Dgemm(bool ta, double alpha, const Eigen::Ref<const Eigen::MatrixXd>& A,
           const Eigen::Ref<const Eigen::MatrixXd>& B, double beta, Eigen::Ref<Eigen::MatrixXd> C) {
  const int m = static_cast<int>(C.rows()), n = static_cast<int>(C.cols());
  const int k = static_cast<int>(ta ? A.rows() : A.cols());
  const int lda = static_cast<int>(A.outerStride()), ldb = static_cast<int>(B.outerStride());
  const int ldc = static_cast<int>(C.outerStride());
  dgemm_(ta ? "T" : "N", "N", &m, &n, &k, &alpha, A.data(), &lda, B.data(), &ldb, &beta, C.data(), &ldc, 1, 1);
}

// Below this many multiply-adds a call is not worth a thread.
constexpr double kWorkPerThread = 2e6;

int ThreadsFor(double work, int threads) {
  return std::max(1, std::min(threads, static_cast<int>(work / kWorkPerThread)));
}

}  // namespace

bool GemmUsesAvx512() { return HaveAvx512() && !force_blas.load(); }
void GemmForceBlas(bool force) { force_blas.store(force); }

void GemmTN(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
            Eigen::Ref<Eigen::MatrixXd> C, int threads) {
  const Index n = A.rows(), p = A.cols(), b = B.cols();
  if (p == 0 || b == 0) return;
  if (n == 0) {
    C.setZero();
    return;
  }
  if (!GemmUsesAvx512()) {
    Dgemm(true, 1.0, A, B, 0.0, C);
    return;
  }
  const int t = ThreadsFor(double(n) * p * b, threads);
  const Index tiles = (p + 3) / 4;
  Parallel(t, [&](int i) {
    const Index first = tiles * i / t * 4, last = std::min(p, tiles * (i + 1) / t * 4);
    if (first < last) TnAvx512(n, first, last, b, A.data(), A.outerStride(), B.data(), B.outerStride(), C.data(),
                               C.outerStride());
  });
}

void GemmNN(double alpha, const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
            double beta, Eigen::Ref<Eigen::MatrixXd> C, int threads) {
  const Index n = A.rows(), p = A.cols(), b = B.cols();
  if (n == 0 || b == 0) return;
  if (p == 0) {
    if (beta == 0) C.setZero(); else C *= beta;
    return;
  }
  if (!GemmUsesAvx512()) {
    Dgemm(false, alpha, A, B, beta, C);
    return;
  }
  const int t = ThreadsFor(double(n) * p * b, threads);
  const Index tiles = (n + 31) / 32;
  Parallel(t, [&](int i) {
    const Index first = tiles * i / t * 32, last = std::min(n, tiles * (i + 1) / t * 32);
    if (first < last) NnAvx512(first, last, p, b, alpha, A.data(), A.outerStride(), B.data(), B.outerStride(), beta,
                               C.data(), C.outerStride());
  });
}

}  // namespace meshae
