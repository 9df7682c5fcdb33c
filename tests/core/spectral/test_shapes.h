// Shapes for the spectral tests: analytic and free of exact symmetries where a test needs simple eigenvalues.
#pragma once

#include <cmath>

#include <Eigen/Geometry>

#include "core/mesh/primitives.h"

namespace meshae::testing {

// An ellipsoid with a few smooth bumps: no symmetry, so eigenvalues are simple and descriptors informative.
inline TriMesh MakeLumpyEllipsoid(int subdivisions) {
  TriMesh m = MakeIcosphere(subdivisions);
  for (int64_t v = 0; v < m.num_vertices(); ++v) {
    const Eigen::RowVector3d p = m.V.row(v);
    const double bump = 0.15 * std::exp(-8 * (p - Eigen::RowVector3d(0.6, 0.5, 0.6)).squaredNorm()) +
                        0.1 * std::exp(-10 * (p - Eigen::RowVector3d(-0.7, 0.1, -0.7)).squaredNorm());
    m.V.row(v) = Eigen::RowVector3d(1.6 * p.x(), 1.0 * p.y(), 0.7 * p.z()) * (1.0 + bump);
  }
  return m;
}

inline VertexMatrix RigidMotion(const VertexMatrix& V, double angle, const Eigen::Vector3d& axis,
                                const Eigen::RowVector3d& translation) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  return (V * R.transpose()).rowwise() + translation;
}

}  // namespace meshae::testing
