// Thick-restart block Lanczos for the largest eigenvalues of a symmetric operator (the shift-inverted Laplacian of
// eigensolver.h), with every dense step in BLAS-3: the operator is applied to a block of right-hand sides at once,
// the new block is orthogonalised against the whole basis by block classical Gram-Schmidt run twice (two GEMM
// pairs), and a restart keeps the `keep` leading Ritz vectors (one GEMM), so the projected matrix stays the
// diagonal-plus-coupling-block ("Krylov-Schur") form. Dense GEMM, QR and the small symmetric eigenproblem go to
// the system BLAS / LAPACK (OpenBLAS, which picks its kernels for the CPU at run time).
//
// Internal to meshae::spectral; SolveGeneralizedEigenproblem is the public entry point.
#pragma once

#include <cstdint>
#include <functional>

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace meshae {

struct BlockLanczosOptions {
  int nev = 1;          // wanted pairs: the nev algebraically largest eigenvalues
  int block_size = 16;  // vectors per block
  int basis_size = 0;   // Rayleigh-Ritz subspace size, >= keep + block_size
  int keep = 0;         // Ritz vectors kept at a restart, >= nev
  double tolerance = 1e-10;  // a pair has converged when ||Op y - theta y|| <= tolerance * |theta|
  int max_restarts = 100;
  int threads = 1;      // for the dense products (eigensolver_gemm.h)
  uint64_t seed = 1;    // the random starting block (fixed: results are reproducible)
};

struct BlockLanczosResult {
  Eigen::VectorXd theta;     // the `keep` leading Ritz values, descending
  Eigen::VectorXd residual;  // ||Op y - theta y|| of each
  Eigen::MatrixXd vectors;   // n by keep, orthonormal
  int converged = 0;         // leading pairs that satisfy the tolerance, contiguous from the top
  int64_t applications = 0;  // operator applications (columns)
  int restarts = 0;
};

// apply(X) overwrites the n by c block X with Op X. Fails (InternalError) when not converged.
absl::StatusOr<BlockLanczosResult> BlockLanczos(Eigen::Index n,
                                                const std::function<void(Eigen::Ref<Eigen::MatrixXd>)>& apply,
                                                const BlockLanczosOptions& options);

// Sets OpenBLAS's (process-wide) thread count for its lifetime and restores it after; a no-op with another BLAS.
class ScopedBlasThreads {
 public:
  explicit ScopedBlasThreads(int threads);
  ~ScopedBlasThreads();
  ScopedBlasThreads(const ScopedBlasThreads&) = delete;
  ScopedBlasThreads& operator=(const ScopedBlasThreads&) = delete;

 private:
  int previous_ = 0;
};

}  // namespace meshae
