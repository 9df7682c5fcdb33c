// The two dense products of the block eigensolver (eigensolver_block.h), column-major, double:
//   GemmTN: C = A^T B            (A n by p, B n by b: projections onto the basis, n >> p, b)
//   GemmNN: C = alpha A B + beta C  (A n by p, B p by b: basis times small coefficients)
//
// Why not just BLAS: the OpenBLAS in Debian 12 (0.3.21) does not recognise recent Xeons (e.g. family 6 model 207)
// and falls back to its SSE3 "Prescott" kernels, several times slower on these tall-skinny shapes than its AVX-512
// ones (docs/benchmarks.md, "What bounds the eigensolve" and "Figures recorded from earlier measurements").
// Here an AVX-512 kernel is chosen at run time from the CPU's feature bits (__builtin_cpu_supports), so the binary
// still runs on any x86-64; elsewhere, and for tiny sizes, the calls go to dgemm. `threads` splits the work.
#pragma once

#include <Eigen/Core>

namespace meshae {

void GemmTN(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
            Eigen::Ref<Eigen::MatrixXd> C, int threads);
void GemmNN(double alpha, const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
            double beta, Eigen::Ref<Eigen::MatrixXd> C, int threads);

// Whether the AVX-512 kernels are in use (false: plain dgemm). For tests and diagnostics.
bool GemmUsesAvx512();
// Forces dgemm even where AVX-512 is available (tests compare the two paths).
void GemmForceBlas(bool force);

}  // namespace meshae
