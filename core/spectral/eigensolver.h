// The k smallest eigenpairs of the generalized problem L phi = lambda M phi (M diagonal, from CotanLaplacian).
//
// With D = M the problem is the standard symmetric one A psi = lambda psi for A = D^-1/2 L D^-1/2, phi = D^-1/2 psi,
// so Euclidean-orthonormal Krylov vectors give Phi^T M Phi = I directly. Every mode works on the shift-inverted
// operator (A - sigma I)^-1 = D^1/2 (L - sigma D)^-1 D^1/2: one sparse factorisation per shift.
//
// Modes (numbers and the measurements behind the choice: docs/benchmarks.md):
// - Block Lanczos (default): one shift, thick-restart block Lanczos (eigensolver_block.h; block 4, basis ~2.25k)
//   with multi-right-hand-side LDL^T solves (eigensolver_ldlt.h) and re-orthogonalisation through run-time
//   selected AVX-512 kernels (eigensolver_gemm.h). Afterwards L - tau M is factored once more with tau in the
//   widest gap above the k-th eigenvalue: its negative-pivot count (Sylvester's law of inertia) must equal the
//   number of pairs found below tau (count_verified). If it does not (an eigenvalue repeated more often than the
//   block size can lose copies), or anything fails, the Spectra mode runs instead. Faster than the Spectra mode
//   at k = 128 on 5k-15k vertex meshes, where Spectra spends much of its time in memory-bound gemv
//   re-orthogonalisation (docs/benchmarks.md, "Spectrum" and "What bounds the eigensolve").
// - Spectra (block_lanczos = false): Spectra's single-vector shift-invert Lanczos at a small negative shift, which
//   keeps L - sigma D positive definite even with several zero eigenvalues (several components); CHOLMOD
//   supernodal LL^T or Eigen's simplicial LDL^T. On failure (factorisation not positive definite, Lanczos not
//   converged) it retries with a shift ten times larger and a wider Krylov subspace; the final error says which
//   stage failed and with what parameters.
// - Sliced (slice_size > 0; eigensolver_sliced.h): [0, upper), with upper from Weyl's law (lambda_n ~ 4 pi n /
//   area) checked by an inertia count, is cut into slices [sigma_j, sigma_j+1); the LDL^T at each sigma_j counts
//   the eigenvalues below it, so each slice knows how many pairs it must find, and slices run on separate threads.
//   Measured no faster here (more Lanczos steps in all), kept for large k.
//
// Results: ascending eigenvalues, lambda_0 clamped to >= 0, each eigenvector's sign fixed so that its
// largest-magnitude entry is positive. Meshes below dense_threshold vertices use a dense solver.
#pragma once

#include <string>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/common/cancel_check.h"
#include "core/spectral/laplacian.h"

namespace meshae {

enum class SparseFactorization {
  kCholmodSupernodal,  // SuiteSparse CHOLMOD, supernodal LL^T (BLAS-backed)
  kEigenSimplicialLdlt,  // Eigen's SimplicialLDLT with AMD ordering
};

struct EigensolverOptions {
  int k = 128;
  // Target number of eigenpairs per slice (Spectra, one slice per thread); 0 (the default) disables slicing: one
  // shift, block Lanczos unless block_lanczos is false.
  int slice_size = 0;
  // Threads: the block method's triangular solves (split by right-hand sides) and OpenBLAS (whose process-wide
  // thread count is set to this for the duration of the solve, then restored); the slices of the sliced mode.
  // 1 by default: 2 threads gain a little on an idle 2-core machine, but when the cores are shared (a server
  // running several requests, a build beside it) every one of the fork-join points waits for a descheduled thread,
  // which made the FAUST_r k = 128 solve several times slower with a compiler on the other core
  // (docs/benchmarks.md, "Threads under shared cores"). Parallelism across requests is the better use of cores.
  int threads = 1;
  // One shift: block Lanczos with BLAS-3 solves and orthogonalisation (true), falling back to Spectra's single-
  // vector Lanczos when it fails; false goes straight to Spectra.
  bool block_lanczos = true;
  int block_size = 0;  // block Lanczos vectors per block; 0: 4 (fewest operator applications, eigensolver.h)
  // Factorisation for the single-shift mode. Slices always use Eigen's LDL^T, which handles the indefinite
  // shifted matrices and yields the inertia. (Measured on 5k-15k vertex meshes, Eigen's simplicial LDL^T also
  // factors faster than CHOLMOD's supernodal LL^T: docs/benchmarks.md, "Figures recorded from earlier
  // measurements".)
  SparseFactorization factorization = SparseFactorization::kEigenSimplicialLdlt;
  // Shift relative to the mean diagonal of M^-1 L (a scale of the mesh's spectrum), so the choice does not
  // depend on units. The actual shift is -relative_shift * mean(L_ii / M_ii).
  double relative_shift = 1e-6;
  int max_retries = 3;
  // Krylov subspace size, clipped to #V. 0: Spectra max(2k + 1, k + 32); block Lanczos ~2.25k (eigensolver.cc).
  int krylov_dimension = 0;
  double tolerance = 1e-10;  // Spectra's relative convergence tolerance on Ritz values
  int max_restarts = 1000;
  // Below this many vertices (or when k is close to #V) a dense solver is used: Lanczos buys nothing there.
  int dense_threshold = 600;
  // Consulted before every Lanczos step of the block and Spectra modes (one pair of triangular solves, milliseconds
  // even at 100k vertices) and between attempts; its status ends the solve at once. The factorisations themselves
  // are not interrupted, nor the sliced mode's threads or the dense solver of small meshes.
  CancelCheck cancel;
};

struct EigenBasis {
  Eigen::VectorXd values;   // k, ascending
  Eigen::MatrixXd vectors;  // #V by k, M-orthonormal
  // Diagnostics.
  double shift = 0;
  int attempts = 0;
  int64_t operator_applications = 0;  // Lanczos steps (one triangular solve pair each)
  double factorization_seconds = 0;
  double lanczos_seconds = 0;
  bool dense = false;
  int slices = 1;                 // 1 for the single-shift mode
  bool count_verified = false;    // every eigenvalue below the last one found, as counted by inertia
  bool block_lanczos = false;     // solved by the block method (no fallback)
  double verification_seconds = 0;
};

absl::StatusOr<EigenBasis> SolveGeneralizedEigenproblem(const LaplacianAndMass& lm,
                                                        const EigensolverOptions& options = {});

// max |Phi^T M Phi - I|, the orthonormality error meshae-lab reports.
double OrthonormalityError(const Eigen::MatrixXd& phi, const Eigen::VectorXd& mass);

}  // namespace meshae
