#include "core/fmap/orientation.h"

#include <cmath>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "core/spectral/face_gradients.h"

namespace meshae {

absl::StatusOr<std::vector<Eigen::MatrixXd>> OrientationOperators(const TriMesh& mesh, const Eigen::MatrixXd& basis,
                                                                  const Eigen::MatrixXd& functions) {
  const Eigen::Index nv = mesh.num_vertices();
  const Eigen::Index nf = mesh.num_faces();
  if (mesh.empty()) return absl::InvalidArgumentError("OrientationOperators: empty mesh");
  if (basis.rows() != nv || functions.rows() != nv || basis.cols() == 0) {
    return absl::InvalidArgumentError(absl::StrCat("OrientationOperators: the mesh has ", nv, " vertices, the basis ",
                                                   basis.rows(), " by ", basis.cols(), " and the functions ",
                                                   functions.rows(), " rows"));
  }
  if (mesh.F.minCoeff() < 0 || mesh.F.maxCoeff() >= nv) {
    return absl::InvalidArgumentError(
        absl::StrCat("OrientationOperators: face indices outside [0, ", nv, ")"));
  }
  const Eigen::Index k = basis.cols();
  // Per face: the gradients of the three hat functions (grad B_j = n x e_j / (2 area), e_j the edge opposite
  // vertex j in counter-clockwise order), so that grad_t g = sum_j g_j grad B_j. The basis gradients are
  // gathered once (3 rows of F by k) and reused by every descriptor.
  Eigen::MatrixXd grad_basis[3] = {Eigen::MatrixXd::Zero(nf, k), Eigen::MatrixXd::Zero(nf, k),
                                   Eigen::MatrixXd::Zero(nf, k)};
  Eigen::MatrixXd hat_grads(nf, 9);  // per face: grad B_0, grad B_1, grad B_2
  Eigen::MatrixXd normals(nf, 3);
  // S^T R is O: row t of S is (area_t / 3) times the sum of the basis at its corners (the vertex-area average
  // of the per-face quantity), row t of R is <u_t, grad_t phi> for u_t = n_t x grad_t f.
  Eigen::MatrixXd corner_sum = Eigen::MatrixXd::Zero(nf, k);
  for (Eigen::Index t = 0; t < nf; ++t) {
    const Eigen::Vector3d p[3] = {mesh.V.row(mesh.F(t, 0)).transpose(), mesh.V.row(mesh.F(t, 1)).transpose(),
                                  mesh.V.row(mesh.F(t, 2)).transpose()};
    const FaceHatGradients face = HatGradientsOfFace(p);
    hat_grads.row(t).setZero();
    normals.row(t).setZero();
    if (!face.valid) continue;
    const double twice_area = face.twice_area;
    normals.row(t) = face.normal.transpose();
    for (int j = 0; j < 3; ++j) {
      const Eigen::Vector3d g = face.grads.col(j);
      hat_grads.block<1, 3>(t, 3 * j) = g.transpose();
      const auto phi = basis.row(mesh.F(t, j));
      for (int c = 0; c < 3; ++c) grad_basis[c].row(t) += g(c) * phi;
      corner_sum.row(t) += (twice_area / 6.0) * phi;
    }
  }
  std::vector<Eigen::MatrixXd> operators;
  operators.reserve(functions.cols());
  Eigen::MatrixXd rotated(nf, 3);  // u_t = n_t x grad_t f
  for (Eigen::Index i = 0; i < functions.cols(); ++i) {
    for (Eigen::Index t = 0; t < nf; ++t) {
      Eigen::Vector3d g = Eigen::Vector3d::Zero();
      for (int j = 0; j < 3; ++j) g += functions(mesh.F(t, j), i) * hat_grads.block<1, 3>(t, 3 * j).transpose();
      const Eigen::Vector3d n = normals.row(t).transpose();
      rotated.row(t) = n.cross(g).transpose();
    }
    const Eigen::MatrixXd along = rotated.col(0).asDiagonal() * grad_basis[0] +
                                  rotated.col(1).asDiagonal() * grad_basis[1] +
                                  rotated.col(2).asDiagonal() * grad_basis[2];
    operators.push_back(corner_sum.transpose() * along);
  }
  return operators;
}

}  // namespace meshae
