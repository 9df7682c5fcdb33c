#include "core/spectral/laplacian.h"

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "core/mesh/primitives.h"

namespace meshae {
namespace {

TEST(CotanLaplacianTest, SymmetricWithZeroRowSums) {
  const TriMesh sphere = MakeIcosphere(4);
  const LaplacianAndMass lm = CotanLaplacian(sphere.V, sphere.F);
  const SparseMatrixD asym = lm.L - SparseMatrixD(lm.L.transpose());
  EXPECT_LT(asym.cwiseAbs().sum(), 1e-9);
  const Eigen::VectorXd row_sums = lm.L * Eigen::VectorXd::Ones(sphere.num_vertices());
  EXPECT_LT(row_sums.cwiseAbs().maxCoeff(), 1e-10);
}

TEST(CotanLaplacianTest, MassSumsToSurfaceArea) {
  const TriMesh grid = MakeGrid(10, 20, 2.0, 3.0);
  const LaplacianAndMass lm = CotanLaplacian(grid.V, grid.F);
  EXPECT_NEAR(lm.M.sum(), 6.0, 1e-6);
  EXPECT_TRUE((lm.M.array() > 0).all());
}

TEST(CotanLaplacianTest, DirichletEnergyOfLinearFunctionEqualsAreaOnPlane) {
  // For f = x on a flat domain, f^T L f = integral |grad f|^2 = area: the cotangent formula is exact on P1.
  const TriMesh grid = MakeGrid(7, 9, 2.0, 1.5);
  const LaplacianAndMass lm = CotanLaplacian(grid.V, grid.F);
  const Eigen::VectorXd x = grid.V.col(0);
  EXPECT_NEAR(x.dot(lm.L * x), 3.0, 1e-7);  // the 1e-10 in the cotangent biases it slightly
}

TEST(CotanLaplacianTest, DegenerateTrianglesKeepLFiniteAndPsd) {
  // A grid where one vertex is moved onto the segment of its neighbours: zero-angle and 180-degree corners,
  // as in the GALLOP elephant mesh.
  TriMesh grid = MakeGrid(4, 4);
  grid.V.row(6) = 0.5 * (grid.V.row(5) + grid.V.row(7));  // collinear with its row neighbours
  grid.V(6, 1) = grid.V(5, 1);
  // And a face with a repeated vertex, which must contribute nothing.
  grid.F.conservativeResize(grid.F.rows() + 1, 3);
  grid.F.row(grid.F.rows() - 1) << 0, 0, 1;
  const LaplacianAndMass lm = CotanLaplacian(grid.V, grid.F);
  const Eigen::MatrixXd dense(lm.L);
  EXPECT_TRUE(dense.allFinite());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (dense + dense.transpose()));
  EXPECT_GT(es.eigenvalues().minCoeff(), -1e-6 * es.eigenvalues().maxCoeff());
  EXPECT_LT((dense * Eigen::VectorXd::Ones(dense.rows())).cwiseAbs().maxCoeff(), 1e-6 * dense.cwiseAbs().maxCoeff());
}

}  // namespace
}  // namespace meshae
