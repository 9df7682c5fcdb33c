// The triangle mesh every meshae module exchanges: V (#V by 3, double) and F (#F by 3, int, 0-based,
// counter-clockwise). Row-major so that a vertex's xyz are contiguous (Draco, LibTorch and file writers take
// them as-is).
#pragma once

#include <cstdint>

#include <Eigen/Core>

namespace meshae {

using VertexMatrix = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;  // #V by 3
using FaceMatrix = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;       // #F by 3

struct TriMesh {
  VertexMatrix V;
  FaceMatrix F;

  int64_t num_vertices() const { return V.rows(); }
  int64_t num_faces() const { return F.rows(); }
  bool empty() const { return V.rows() == 0 || F.rows() == 0; }
};

}  // namespace meshae
