#include "core/spectral/tangent_frames.h"

#include <cmath>

#include <Eigen/Geometry>

namespace meshae {

TangentFrames ComputeTangentFrames(const VertexMatrix& V, const FaceMatrix& F) {
  const int64_t nv = V.rows();
  VertexMatrix unit_sum = VertexMatrix::Zero(nv, 3);
  VertexMatrix area_sum = VertexMatrix::Zero(nv, 3);
  for (int64_t f = 0; f < F.rows(); ++f) {
    const Eigen::RowVector3d a = V.row(F(f, 0));
    const Eigen::RowVector3d cross = (V.row(F(f, 1)) - a).cross(V.row(F(f, 2)) - a);
    const double norm = cross.norm();
    if (!(norm > 0) || !std::isfinite(norm)) continue;
    for (int c = 0; c < 3; ++c) {
      unit_sum.row(F(f, c)) += cross / norm;
      area_sum.row(F(f, c)) += cross;
    }
  }
  TangentFrames frames;
  frames.normals.resize(nv, 3);
  frames.basis_x.resize(nv, 3);
  frames.basis_y.resize(nv, 3);
  const Eigen::RowVector3d ex(1, 0, 0), ey(0, 1, 0), ez(0, 0, 1);
  for (int64_t v = 0; v < nv; ++v) {
    Eigen::RowVector3d n = unit_sum.row(v);
    if (!(n.norm() > 1e-12)) n = area_sum.row(v);
    n = n.norm() > 1e-300 ? Eigen::RowVector3d(n.normalized()) : ez;
    const Eigen::RowVector3d reference = std::abs(n.dot(ex)) >= 0.9 ? ey : ex;
    const Eigen::RowVector3d x = (reference - reference.dot(n) * n).normalized();
    frames.normals.row(v) = n;
    frames.basis_x.row(v) = x;
    frames.basis_y.row(v) = n.cross(x);
  }
  return frames;
}

}  // namespace meshae
