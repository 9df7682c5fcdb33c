#include "core/spectral/gradient.h"

#include <algorithm>
#include <vector>

#include <Eigen/Dense>

namespace meshae {
namespace {

// Sorted, de-duplicated one-ring of every vertex (compressed rows), from the face edges.
void OneRings(int64_t nv, const FaceMatrix& F, std::vector<int64_t>& offsets, std::vector<int>& neighbours) {
  std::vector<std::pair<int, int>> edges;
  edges.reserve(static_cast<size_t>(F.rows()) * 6);
  for (int64_t f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      if (a == b) continue;
      edges.emplace_back(a, b);
      edges.emplace_back(b, a);
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  offsets.assign(nv + 1, 0);
  for (const auto& e : edges) ++offsets[e.first + 1];
  for (int64_t v = 0; v < nv; ++v) offsets[v + 1] += offsets[v];
  neighbours.resize(edges.size());
  for (size_t i = 0; i < edges.size(); ++i) neighbours[i] = edges[i].second;
}

}  // namespace

GradientOperators ComputeGradientOperators(const VertexMatrix& V, const FaceMatrix& F, const TangentFrames& frames,
                                           const GradientOptions& options) {
  const int64_t nv = V.rows();
  std::vector<int64_t> offsets;
  std::vector<int> ring;
  OneRings(nv, F, offsets, ring);

  std::vector<Eigen::Triplet<double>> tx, ty;
  tx.reserve(ring.size() + nv);
  ty.reserve(ring.size() + nv);
  Eigen::MatrixXd E;
  for (int64_t i = 0; i < nv; ++i) {
    const int64_t begin = offsets[i], degree = offsets[i + 1] - offsets[i];
    if (degree == 0) continue;  // isolated vertex: zero gradient
    E.resize(degree, 2);
    for (int64_t j = 0; j < degree; ++j) {
      const Eigen::RowVector3d d = V.row(ring[begin + j]) - V.row(i);
      E(j, 0) = d.dot(frames.basis_x.row(i));
      E(j, 1) = d.dot(frames.basis_y.row(i));
    }
    Eigen::Matrix2d normal = E.transpose() * E;
    normal.diagonal().array() += options.regularization;
    const Eigen::MatrixXd weights = normal.ldlt().solve(E.transpose());  // 2 by degree
    double sum_x = 0, sum_y = 0;
    for (int64_t j = 0; j < degree; ++j) {
      tx.emplace_back(i, ring[begin + j], weights(0, j));
      ty.emplace_back(i, ring[begin + j], weights(1, j));
      sum_x += weights(0, j);
      sum_y += weights(1, j);
    }
    tx.emplace_back(i, i, -sum_x);
    ty.emplace_back(i, i, -sum_y);
  }
  GradientOperators ops;
  ops.grad_x.resize(nv, nv);
  ops.grad_y.resize(nv, nv);
  ops.grad_x.setFromTriplets(tx.begin(), tx.end());
  ops.grad_y.setFromTriplets(ty.begin(), ty.end());
  ops.grad_x.makeCompressed();
  ops.grad_y.makeCompressed();
  return ops;
}

}  // namespace meshae
