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
  // Target number of eigenpairs per slice; 0 disables slicing (one shift-invert run for all k).
  int slice_size = 32;
  // Threads for the slices (each slice is single-threaded). 1 runs them in order.
  int threads = 2;
  // Factorisation for the single-shift mode. Slices always use Eigen's LDL^T, which handles the indefinite
  // shifted matrices and yields the inertia. (Measured on 5k-15k vertex meshes, Eigen's simplicial LDL^T also
  // factors 2-3x faster than CHOLMOD's supernodal LL^T: docs/benchmarks.md.)
  SparseFactorization factorization = SparseFactorization::kEigenSimplicialLdlt;
  // Shift relative to the mean diagonal of M^-1 L (a scale of the mesh's spectrum), so the choice does not
  // depend on units. The actual shift is -relative_shift * mean(L_ii / M_ii).
  double relative_shift = 1e-6;
  int max_retries = 3;
  // Krylov subspace size: max(2k + 1, k + 32) by default (0), clipped to #V.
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
};

absl::StatusOr<EigenBasis> SolveGeneralizedEigenproblem(const LaplacianAndMass& lm,
                                                        const EigensolverOptions& options = {});

// max |Phi^T M Phi - I|, the orthonormality error meshae-lab reports.
double OrthonormalityError(const Eigen::MatrixXd& phi, const Eigen::VectorXd& mass);

}  // namespace meshae
