// The k smallest eigenpairs of the generalized problem L phi = lambda M phi (M diagonal, from CotanLaplacian).
//
// Method: with D = M, the problem is the standard symmetric one A psi = lambda psi for A = D^-1/2 L D^-1/2 and
// phi = D^-1/2 psi. Spectra's Lanczos runs in shift-invert mode: the operator (A - sigma I)^-1 =
// D^1/2 (L - sigma D)^-1 D^1/2 needs one sparse factorisation of L - sigma D per shift, and the Euclidean Lanczos
// vectors give Phi^T M Phi = I directly.
//
// Spectrum slicing (the default for large k): a single Lanczos run for k = 128 spends most of its time
// re-orthogonalising against a basis of ~2k vectors (memory-bound, quadratic in k). Instead the interval
// [0, upper) that holds the k smallest eigenvalues (upper from Weyl's law, lambda_n ~ 4 pi n / area, checked
// with an inertia count) is cut into slices [sigma_j, sigma_j+1). The LDL^T factorisation at each sigma_j gives,
// by Sylvester's law of inertia, the exact number of eigenvalues below sigma_j, so every slice knows how many
// eigenpairs it must find; each slice runs shift-invert Lanczos at sigma_j selecting the eigenvalues just above
// it (largest algebraic values of the inverted operator). Slices are independent and run on separate threads.
// A slice that finds fewer pairs than its count (Lanczos can miss copies of an exactly repeated eigenvalue) is
// retried with a wider subspace, and if that fails the whole solve falls back to a single shift. The union is
// finally M-orthonormalised with a Rayleigh-Ritz step when slices meet at nearly equal eigenvalues.
//
// Default (slice_size = 0, block_lanczos = true): ONE shift, thick-restart BLOCK Lanczos (eigensolver_block.h)
// on (A - sigma I)^-1, block size 4, basis ~2.25k, keep k + 1 + k/4 at restarts; operator = our multi-RHS LDL^T
// triangular solves (eigensolver_ldlt.h, CHOLMOD simplicial LDL^T + AMD); orthogonalisation = block CGS2 through
// runtime-dispatched AVX-512 kernels (eigensolver_gemm.h). Afterwards L - tau M is factored once more with tau in
// the widest gap above the k-th eigenvalue; its negative-pivot count must equal the pairs found below tau
// (count_verified), otherwise, or on any failure, Spectra's single-vector solve below runs instead.
// Why (k = 128, tools: /tmp harness, 2-core Xeon model 207 shared with concurrent builds, load 2.5-6, so wall
// times are inflated 2-3x and noisy; all variants run interleaved):
//   - Spectra single shift: 323 (FAUST) / 388 (elephant) applications; 0.48-1.2 s / 2.4-3.4 s; 45-55% in gemv
//     re-orthogonalisation.
//   - Block Lanczos b = 4: 416 / 544 applications, 0.60-0.73 s / 1.7 s; b = 8: 544 / 544; b = 16: 672; b = 32:
//     1184 (FAUST). Larger blocks need many more applications: the Krylov degree per basis size drops.
//   - OpenBLAS 0.3.21 does not know this CPU and runs its SSE3 "Prescott" kernels: dgemm at 4-7 GF/s on these
//     shapes vs 8-53 GF/s with OPENBLAS_CORETYPE=SkylakeX; hence eigensolver_gemm.h.
//   - Eigenvalues equal Spectra's to 3e-12 (FAUST) / 6e-11 (elephant) relative; Phi^T M Phi = I to 1e-14.
//   - Orthogonalisation is 4 n m^2 flops (m = basis size ~290): 1.7 GFlop on FAUST, 5.2 on the elephant; that, not
//     the factorisation (8-10 ms / 30-40 ms) or the solves (~20% of the time), bounds the method.
//
// The single-shift mode factors L - sigma D at a small negative sigma, which keeps the matrix positive definite
// even with several zero eigenvalues (several components): CHOLMOD supernodal or Eigen's simplicial LDL^T.
//
// Results: ascending eigenvalues, lambda_0 clamped to >= 0, each eigenvector's sign fixed so that its
// largest-magnitude entry is positive. On failure (factorisation not positive definite, Lanczos not converged)
// the solve is retried with a shift ten times larger and a wider Krylov subspace; the final error says which
// stage failed and with what parameters.
#pragma once

#include <string>

#include <Eigen/Core>

#include "absl/status/statusor.h"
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
  int threads = 2;
  // One shift: block Lanczos with BLAS-3 solves and orthogonalisation (true), falling back to Spectra's single-
  // vector Lanczos when it fails; false goes straight to Spectra.
  bool block_lanczos = true;
  int block_size = 0;  // block Lanczos vectors per block; 0: 4 (fewest operator applications, eigensolver.h)
  // Factorisation for the single-shift mode. Slices always use Eigen's LDL^T, which handles the indefinite
  // shifted matrices and yields the inertia. (Measured on 5k-15k vertex meshes, Eigen's simplicial LDL^T also
  // factors 2-3x faster than CHOLMOD's supernodal LL^T: docs/benchmarks.md.)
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
