// Per-face gradients of the three linear hat functions of a triangle, shared by every per-face differential
// operator (heat-method geodesics, orientation operators): grad B_j = n x e_j / (2 area), with e_j the edge opposite
// corner j in counter-clockwise order, so that grad f on the face = sum_j f_j grad B_j.
#pragma once

#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace meshae {

struct FaceHatGradients {
  bool valid = false;        // false for zero-area (or non-finite) faces: every field below is then zero
  double twice_area = 0;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // unit, from the counter-clockwise winding
  Eigen::Matrix3d grads = Eigen::Matrix3d::Zero();   // column j: grad B_j
};

inline FaceHatGradients HatGradientsOfFace(const Eigen::Vector3d (&p)[3]) {
  FaceHatGradients out;
  const Eigen::Vector3d cross = (p[1] - p[0]).cross(p[2] - p[0]);
  const double twice_area = cross.norm();
  if (!(twice_area > 0) || !std::isfinite(twice_area)) return out;
  out.valid = true;
  out.twice_area = twice_area;
  out.normal = cross / twice_area;
  for (int j = 0; j < 3; ++j) out.grads.col(j) = out.normal.cross(p[(j + 2) % 3] - p[(j + 1) % 3]) / twice_area;
  return out;
}

}  // namespace meshae
