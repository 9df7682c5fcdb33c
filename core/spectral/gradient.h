// Vertex-based gradient operators in each vertex's tangent frame (docs/design.md section 6), as DiffusionNet uses them:
// for vertex i with one-ring neighbours j, the edge vectors e_ij = (<v_j - v_i, X_i>, <v_j - v_i, Y_i>) form the
// rows of E, and the gradient of f at i is the regularised least-squares fit
//   g_i = (E^T E + eps I)^-1 E^T (f_N - f_i)
// whose two rows become row i of the sparse matrices gradX and gradY (so that gradX f, gradY f are the
// components of grad f along X_i, Y_i).
#pragma once

#include "core/mesh/tri_mesh.h"
#include "core/spectral/laplacian.h"
#include "core/spectral/tangent_frames.h"

namespace meshae {

struct GradientOptions {
  // eps above. In the units of squared edge lengths, like the authors' code (1e-5 on meshes of roughly unit
  // size); it only matters for vertices whose one-ring does not span the tangent plane.
  double regularization = 1e-5;
};

struct GradientOperators {
  SparseMatrixD grad_x;  // #V by #V
  SparseMatrixD grad_y;  // #V by #V
};

GradientOperators ComputeGradientOperators(const VertexMatrix& V, const FaceMatrix& F, const TangentFrames& frames,
                                           const GradientOptions& options = {});

}  // namespace meshae
