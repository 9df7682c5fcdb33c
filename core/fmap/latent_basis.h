// Consistent Latent Basis (CLB) and Canonical Consistent Latent Basis (CCLB) of a functional map network
// (docs/design.md section 4; Huang et al. 2019).
//
// CLB: Y = [Y_1; ...; Y_n] (n k1 by k1) minimising sum_(i->j) ||C_ij Y_i - Y_j||^2 subject to
// sum_i Y_i^T Y_i = n I: the k1 eigenvectors of the block matrix W with the smallest eigenvalues, scaled by
// sqrt(n) (the n I scaling keeps code magnitudes independent of the collection size). W is symmetric PSD.
// CCLB: E = sum_i Y_i[:, :k2]^T diag(lambda_i[:k1]) Y_i[:, :k2] is diagonalised, E U = U diag(nu) ascending;
// Ytilde_i = Y_i[:, :k2] U, limit-shape eigenvalues nu / n (the first set to 0). U removes the rotation freedom
// of the CLB, so Ytilde is defined up to signs (fixed below) and rotations inside repeated nu.
#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "absl/status/statusor.h"
#include "core/fmap/map_network.h"

namespace meshae {

struct LatentBasisOptions {
  int k1 = 48;  // size of the per-edge maps (must equal the network's k)
  int k2 = 45;  // CCLB size, <= k1
  // W of at most this many rows (n k1) is solved densely: Lanczos buys nothing there, and the dense solver
  // handles exactly repeated eigenvalues (identical shapes), which single-vector Lanczos cannot. Dense cost grows
  // as rows^3 (minutes at 3840 rows: docs/benchmarks.md, "CLB + CCLB"), so the sparse path is used above a few
  // hundred rows; if it fails or its inertia check finds missed eigenvalues, W of up to 2000 rows is still solved
  // densely, larger W is an error.
  int dense_threshold = 500;
  // Shift-invert shift, relative to the mean diagonal of W: slightly negative so W - sigma I stays positive
  // definite although W is only semi-definite (consistent maps give eigenvalue 0).
  double relative_shift = 1e-6;
  int krylov_dimension = 0;  // 0: min(n k1, max(2 k1 + 1, k1 + 32))
  double tolerance = 1e-10;
  int max_iterations = 1000;
  // The result must satisfy max |sum_i Y_i^T Y_i - n I| <= constraint_tolerance * n, else Internal.
  double constraint_tolerance = 1e-9;
};

// Rows of W: shape i occupies rows [i k, (i + 1) k). For each directed edge i -> j: W_ii += C_ij^T C_ij,
// W_jj += I, W_ij -= C_ij^T, W_ji -= C_ij (weight 1).
Eigen::SparseMatrix<double> AssembleLatentBasisMatrix(const MapNetwork& network);

struct ConsistentLatentBasis {
  std::vector<Eigen::MatrixXd> Y;     // per shape, k1 by k1
  Eigen::VectorXd w_eigenvalues;      // the k1 smallest eigenvalues of W, ascending
  double constraint_error = 0;        // max |sum_i Y_i^T Y_i - n I|
  bool dense = false;                 // dense solver used
  int operator_applications = 0;      // shift-invert solves (sparse path)
  double seconds = 0;
};

// InvalidArgument for k1 != network.k(), k1 < 1 or options.k2 outside [1, k1] (checked here too so that a bad
// configuration fails before the eigensolve); FailedPrecondition for a disconnected network (naming the
// unreachable shape); Internal when the eigensolver fails or the constraint check does not hold.
absl::StatusOr<ConsistentLatentBasis> SolveConsistentLatentBasis(const MapNetwork& network,
                                                                 const LatentBasisOptions& options = {});

// CLB of a network whose shapes fall into categories (one template each, linked to the other templates), made
// robust to poor links between categories. The joint solve above picks the k1 directions of smallest W energy
// over the whole network; when the template links are much worse than the maps inside a category (different
// animals: non-isometric, matched without labels), the chosen span no longer contains each category's own most
// consistent directions (measured on GALLOP horse + camel at k1 33 / k2 26: the horse's codec error is many times
// larger jointly than alone; docs/benchmarks.md, "Category-aligned CLB (several categories)"). Here instead:
//   1. each category's CLB is solved on its own sub-network (sum over its shapes of Y_i^T Y_i = n_c I), so each
//      category keeps its own k2 most consistent directions, exactly as if it were alone;
//   2. the categories' first k2 columns are aligned by one k2 by k2 rotation each, chosen to minimise the W
//      energy of the edges between categories (orthogonal Procrustes, then block-coordinate sweeps), so that a
//      latent code means the same in every category as far as the links can tell.
// Columns k2.. stay per category (the CCLB does not use them). The result satisfies sum_i Y_i^T Y_i = n I like
// the joint one; with one category it is the joint solve. `shape_categories[i]`: category of shape i, ids in
// [0, #categories); each category's shapes must be connected among themselves. w_eigenvalues: each column's
// energy under the whole W (Rayleigh quotients). Errors as SolveConsistentLatentBasis's, plus InvalidArgument
// for a category list of the wrong length or an empty category.
absl::StatusOr<ConsistentLatentBasis> SolveCategoryAlignedLatentBasis(const MapNetwork& network,
                                                                      const std::vector<int>& shape_categories,
                                                                      const LatentBasisOptions& options = {});

struct CanonicalLatentBasis {
  std::vector<Eigen::MatrixXd> Ytilde;  // per shape, k1 by k2
  Eigen::VectorXd limit_eigenvalues;    // k2, nu / n ascending, the first set to 0
  Eigen::MatrixXd U;                    // k2 by k2, E U = U diag(nu)
  double seconds = 0;
};

// `shape_eigenvalues[i]`: Laplacian eigenvalues of shape i (at least k1, ascending). Column signs of Ytilde are
// fixed so that the largest-magnitude entry of each column, over all shapes stacked, is positive.
// InvalidArgument for k2 < 1, k2 > k1, or eigenvalue vectors of the wrong count or length.
absl::StatusOr<CanonicalLatentBasis> SolveCanonicalLatentBasis(const ConsistentLatentBasis& clb,
                                                               const std::vector<Eigen::VectorXd>& shape_eigenvalues,
                                                               int k2);

// Basis of a shape s outside the network from the template's: Ytilde_s = C_ts Ytilde_t, C_ts (k1 by k1) the map
// template -> s. InvalidArgument when the sizes do not chain.
absl::StatusOr<Eigen::MatrixXd> ShapeBasisFromTemplate(const Eigen::MatrixXd& C_template_to_shape,
                                                       const Eigen::MatrixXd& Ytilde_template);

// Mean over edges of ||C_ij B_i - B_j||_F / ||B_j||_F for per-shape bases B (k1 by any width; Y or Ytilde):
// 0 for a perfectly consistent network. InvalidArgument for the wrong count or row size.
absl::StatusOr<double> LatentBasisConsistencyError(const MapNetwork& network,
                                                   const std::vector<Eigen::MatrixXd>& bases);

// CLB + CCLB in one call, with the CCLB's consistency error (LatentBasisConsistencyError of Ytilde): what
// meshae-lab fmn reports. Errors as the two solvers'.
struct LatentBasis {
  ConsistentLatentBasis clb;
  CanonicalLatentBasis cclb;
  double consistency_error = 0;
};
absl::StatusOr<LatentBasis> ComputeLatentBasis(const MapNetwork& network,
                                               const std::vector<Eigen::VectorXd>& shape_eigenvalues,
                                               const LatentBasisOptions& options = {});
// The same with SolveCategoryAlignedLatentBasis as the CLB step (the joint one when there is one category).
absl::StatusOr<LatentBasis> ComputeLatentBasis(const MapNetwork& network,
                                               const std::vector<Eigen::VectorXd>& shape_eigenvalues,
                                               const std::vector<int>& shape_categories,
                                               const LatentBasisOptions& options = {});

}  // namespace meshae
