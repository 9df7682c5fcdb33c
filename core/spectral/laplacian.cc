#include "core/spectral/laplacian.h"

#include <vector>

#include <Eigen/Geometry>

namespace meshae {

LaplacianAndMass CotanLaplacian(const VertexMatrix& V, const FaceMatrix& F) {
  const int64_t nv = V.rows(), nf = F.rows();
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<size_t>(nf) * 12);
  Eigen::VectorXd mass = Eigen::VectorXd::Zero(nv);

  for (int64_t f = 0; f < nf; ++f) {
    const int idx[3] = {F(f, 0), F(f, 1), F(f, 2)};
    if (idx[0] == idx[1] || idx[1] == idx[2] || idx[0] == idx[2]) continue;
    const Eigen::Vector3d p[3] = {V.row(idx[0]).transpose(), V.row(idx[1]).transpose(), V.row(idx[2]).transpose()};
    for (int corner = 0; corner < 3; ++corner) {
      const int i = idx[(corner + 1) % 3], j = idx[(corner + 2) % 3];
      const Eigen::Vector3d u = p[(corner + 1) % 3] - p[corner], w = p[(corner + 2) % 3] - p[corner];
      const double half_cot = 0.5 * u.dot(w) / (u.cross(w).norm() + 1e-10);
      triplets.emplace_back(i, j, -half_cot);
      triplets.emplace_back(j, i, -half_cot);
      triplets.emplace_back(i, i, half_cot);
      triplets.emplace_back(j, j, half_cot);
    }
    const double third_area = (p[1] - p[0]).cross(p[2] - p[0]).norm() / 6.0;
    for (int c = 0; c < 3; ++c) mass(idx[c]) += third_area;
  }

  LaplacianAndMass out;
  out.L.resize(nv, nv);
  out.L.setFromTriplets(triplets.begin(), triplets.end());  // sums duplicates
  out.L.makeCompressed();
  out.M = mass.array() + 1e-8 * (nv > 0 ? mass.mean() : 0.0);
  return out;
}

}  // namespace meshae
