// Sparse LDL^T of a shifted Laplacian K = L - sigma M for the block eigensolver (eigensolver_block.h).
//
// CHOLMOD computes the factorisation (simplicial LDL^T with AMD ordering: on 5k-15k vertex surface meshes the
// supernodes are tiny, so CHOLMOD's supernodal LL^T is no faster, and METIS/nested dissection saves little fill
// for a much longer analysis: docs/benchmarks.md, "What bounds the eigensolve"). LDL^T without pivoting also works
// for the indefinite matrices of a shift inside the spectrum and gives, by Sylvester's law of inertia, the number
// of eigenvalues below sigma.
//
// The triangular solves are our own: CHOLMOD solves the right-hand sides of a block at most four at a time, which
// measured slow per right-hand side (docs/benchmarks.md, "Figures recorded from earlier measurements"); here each
// pass over the factor updates a whole chunk of right-hand sides stored vertex-major (a short contiguous vector
// per vertex), and several threads take separate chunks. The measurements behind the block method:
// docs/benchmarks.md, "What bounds the eigensolve".
#pragma once

#include <cstdint>
#include <memory>

#include <Eigen/Core>

#include "core/spectral/laplacian.h"

namespace meshae {

class SparseLdlt {
 public:
  SparseLdlt();
  ~SparseLdlt();
  SparseLdlt(const SparseLdlt&) = delete;
  SparseLdlt& operator=(const SparseLdlt&) = delete;

  // Factors K (its lower triangle). The symbolic analysis of the first call is reused by later calls, which
  // must pass the same sparsity pattern. False when CHOLMOD fails or a pivot is zero or not finite.
  bool Factor(const SparseMatrixD& K);
  // Eigenvalues of the pencil below the shift: the number of negative pivots of the last successful Factor.
  int64_t negative_pivots() const { return negative_pivots_; }
  int64_t factor_nonzeros() const;

  // X <- K^-1 X for an #V by nrhs block, the columns split over `threads` threads.
  void Solve(Eigen::Ref<Eigen::MatrixXd> X, int threads) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int64_t negative_pivots_ = 0;
};

}  // namespace meshae
