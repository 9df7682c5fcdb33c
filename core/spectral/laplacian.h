// Cotangent Laplacian and lumped mass matrix (docs/design.md section 2).
//
//   L: positive semi-definite stiffness matrix. For each triangle corner with angle theta opposite edge (i, j):
//      L_ij -= cot/2, L_ji -= cot/2, L_ii += cot/2, L_jj += cot/2, with cot = dot / (|cross| + 1e-10).
//      Rows sum to zero.
//   M: lumped (diagonal) mass, M_ii = one third of the area of the faces around i, plus 1e-8 x mean(M) so that
//      no entry is zero (unreferenced vertices would otherwise make the generalized problem singular).
//
// Degenerate triangles: the + 1e-10 in the cotangent keeps zero-angle corners finite, and faces with a repeated
// vertex contribute nothing (their "edges" are not edges). The per-triangle stiffness stays positive
// semi-definite even in the collinear limit, so L remains PSD and the eigensolver's factorisation stays valid.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "core/mesh/tri_mesh.h"

namespace meshae {

using SparseMatrixD = Eigen::SparseMatrix<double>;  // column-major, the layout Eigen's solvers want

struct LaplacianAndMass {
  SparseMatrixD L;   // #V by #V, symmetric PSD
  Eigen::VectorXd M; // #V, the diagonal of the lumped mass matrix
};

// Requires indices in range (ValidateMesh guarantees it).
LaplacianAndMass CotanLaplacian(const VertexMatrix& V, const FaceMatrix& F);

}  // namespace meshae
