// The functional map solve with Laplacian commutativity (docs/design.md section 3), in closed form row by row.
//
// Given descriptor coefficients A = Phi_s^+ D_s (k_s by d) on the source and B = Phi_t^+ D_t (k_t by d) on the
// target, C_source_to_target (k_t by k_s, a_t = C a_s) minimises
//   ||C A - B||^2 + mu sum_rc mask_rc C_rc^2.
// The penalty is diagonal per row, so the problem separates: row r solves the k_s by k_s SPD system
//   (A A^T + mu diag(mask_r)) c_r^T = A B_r^T.
// A A^T is formed once; each row adds its own diagonal and takes one Cholesky (LDL^T) factorisation.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/spectral/mesh_operators.h"

namespace meshae {

enum class LaplacianMaskKind {
  kPlain,      // (lambda_t,r - lambda_s,c)^2
  kResolvent,  // resolvent of the scaled spectra (Ren et al. 2019); what learning uses
};

struct FunctionalMapSolveOptions {
  double mu = 1e-3;  // weight of the Laplacian commutativity term; 0 gives plain least squares
  LaplacianMaskKind mask = LaplacianMaskKind::kPlain;
};

// k_t by k_s penalty weights for C_source_to_target. Resolvent: both spectra divided by their joint maximum,
// g = lambda^0.5, re = g / (g^2 + 1), im = 1 / (g^2 + 1), mask_rc = (re_t,r - re_s,c)^2 + (im_t,r - im_s,c)^2.
// InvalidArgument for empty or negative/non-finite eigenvalues.
absl::StatusOr<Eigen::MatrixXd> LaplacianCommutativityMask(const Eigen::VectorXd& source_eigenvalues,
                                                           const Eigen::VectorXd& target_eigenvalues,
                                                           LaplacianMaskKind kind);

// Returns C_source_to_target, k_t by k_s, with k_s = source_coefficients.rows() = source_eigenvalues.size() and
// k_t likewise. InvalidArgument on mismatched sizes (also a different descriptor count d), negative mu, or a row
// system that is not positive definite (mu = 0 with fewer independent descriptors than k_s).
absl::StatusOr<Eigen::MatrixXd> SolveFunctionalMap(const Eigen::MatrixXd& source_coefficients,
                                                   const Eigen::MatrixXd& target_coefficients,
                                                   const Eigen::VectorXd& source_eigenvalues,
                                                   const Eigen::VectorXd& target_eigenvalues,
                                                   const FunctionalMapSolveOptions& options = {});

// Phi[:, :k]^T M F: the coefficients of the columns of `functions` (#V by d) in the first k basis functions.
// InvalidArgument when k exceeds the basis or the row counts differ.
absl::StatusOr<Eigen::MatrixXd> ProjectOntoBasis(const Eigen::MatrixXd& basis, const Eigen::VectorXd& mass,
                                                 const Eigen::MatrixXd& functions, int k);

// Convenience: projects the descriptors (#V_s by d, #V_t by d) onto the first k_source / k_target eigenfunctions
// of each shape and solves. Returns C_source_to_target (k_target by k_source).
absl::StatusOr<Eigen::MatrixXd> FunctionalMapFromDescriptors(const MeshOperators& source,
                                                             const Eigen::MatrixXd& source_descriptors,
                                                             const MeshOperators& target,
                                                             const Eigen::MatrixXd& target_descriptors,
                                                             int k_source, int k_target,
                                                             const FunctionalMapSolveOptions& options = {});

// A commutativity term for pairs of linear operators on functions, in the reduced bases: adds
//   weight * sum_i ||C O_i^source - O_i^target C||^2
// to the energy of SolveFunctionalMap. The orientation-preserving operators of core/fmap/orientation.h are the
// reason it exists: unlike the Laplacian mask, these operators are not diagonal, so the term couples the rows of C.
struct OperatorCommutativityTerm {
  std::vector<Eigen::MatrixXd> source_operators;  // each k_s by k_s
  std::vector<Eigen::MatrixXd> target_operators;  // each k_t by k_t, as many as source_operators
  double weight = 0;
};

// Minimises ||C A - B||^2 + mu sum_rc mask_rc C_rc^2 + (the term above) over all k_t k_s entries of C at once:
// the normal equations form one dense SPD system of size k_t k_s (900 for k = 30: cheap, see docs/benchmarks.md,
// "Figures recorded from earlier measurements"), assembled from Kronecker identities rather than by multiplying
// out the k_t k_s square operator matrices. With weight 0 or no operators it equals SolveFunctionalMap.
// InvalidArgument as SolveFunctionalMap, and for operator lists of different lengths, wrong operator sizes, or a
// negative / non-finite weight.
absl::StatusOr<Eigen::MatrixXd> SolveFunctionalMapWithOperators(const Eigen::MatrixXd& source_coefficients,
                                                                const Eigen::MatrixXd& target_coefficients,
                                                                const Eigen::VectorXd& source_eigenvalues,
                                                                const Eigen::VectorXd& target_eigenvalues,
                                                                const OperatorCommutativityTerm& term,
                                                                const FunctionalMapSolveOptions& options = {});

// The value of the energy above (descriptor + Laplacian + operator terms) at C: for tests and diagnostics.
absl::StatusOr<double> FunctionalMapEnergy(const Eigen::MatrixXd& C, const Eigen::MatrixXd& source_coefficients,
                                           const Eigen::MatrixXd& target_coefficients,
                                           const Eigen::VectorXd& source_eigenvalues,
                                           const Eigen::VectorXd& target_eigenvalues,
                                           const OperatorCommutativityTerm& term,
                                           const FunctionalMapSolveOptions& options = {});

}  // namespace meshae
