// The orientation-preserving operators of Ren et al. 2018 ("Continuous and orientation-preserving
// correspondences via functional maps", BCICP), as pyFM's w_orient and Donati et al. 2022 use them.
//
// Intrinsic descriptors (WKS, HKS) and the Laplacian are blind to reflection, so a functional map fit from them
// cannot tell a human's left from its right. The operator
//   Op_f(g) = <n x grad f, grad g>
// (the derivative of g along grad f rotated by +90 degrees in the tangent plane) is not: the rotation direction
// depends on the outward normal, and a mirror image (orientation reversed) turns it into -Op_f. An orientation-
// preserving map T commutes with it for a descriptor f that T preserves; an orientation-reversing map would
// commute with -Op_f instead. Adding ||C O_f^source - O_f^target C||^2 to the map energy therefore favours the
// orientation-preserving one of a symmetric pair of maps.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/mesh/tri_mesh.h"

namespace meshae {

// Per descriptor (column of `functions`, #V by d), the k by k matrix O = Phi^T W Phi of Op_f in the basis
// `basis` (#V by k, M-orthonormal), where W is Op_f weighted by the lumped (barycentric) vertex area:
//   (W g)_v = sum over faces t around v of (area_t / 3) <n_t x grad_t f, grad_t g>
// with per-face (piecewise-linear) gradients and unit face normals from the counter-clockwise winding. Since
// Phi^+ = Phi^T M, this is Phi^+ Op_f Phi for the lumped-area operator Op_f = M^-1 W. Degenerate faces contribute
// nothing. InvalidArgument for an empty mesh, out-of-range face indices, or row counts that differ from #V.
absl::StatusOr<std::vector<Eigen::MatrixXd>> OrientationOperators(const TriMesh& mesh, const Eigen::MatrixXd& basis,
                                                                  const Eigen::MatrixXd& functions);

}  // namespace meshae
