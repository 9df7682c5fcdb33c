#include "core/spectral/gradient.h"

#include <gtest/gtest.h>

#include "core/mesh/primitives.h"
#include "core/spectral/tangent_frames.h"

namespace meshae {
namespace {

TEST(TangentFramesTest, OrthonormalAndAlignedWithTheSphereNormal) {
  const TriMesh sphere = MakeIcosphere(3);
  const TangentFrames frames = ComputeTangentFrames(sphere.V, sphere.F);
  for (int64_t v = 0; v < sphere.num_vertices(); ++v) {
    const Eigen::RowVector3d n = frames.normals.row(v), x = frames.basis_x.row(v), y = frames.basis_y.row(v);
    EXPECT_NEAR(n.norm(), 1, 1e-12);
    EXPECT_NEAR(x.norm(), 1, 1e-12);
    EXPECT_NEAR(y.norm(), 1, 1e-12);
    EXPECT_NEAR(n.dot(x), 0, 1e-12);
    EXPECT_NEAR(n.dot(y), 0, 1e-12);
    EXPECT_GT(n.dot(sphere.V.row(v).normalized()), 0.99);  // outward
  }
}

TEST(TangentFramesTest, UnreferencedAndDegenerateVerticesGetAValidFrame) {
  TriMesh mesh = MakeGrid(2, 2);
  mesh.V.conservativeResize(mesh.V.rows() + 3, 3);
  const int64_t n = mesh.V.rows();
  mesh.V.row(n - 3) << 5, 5, 5;  // unreferenced
  mesh.V.row(n - 2) << 7, 7, 7;  // only in a zero-area face
  mesh.V.row(n - 1) << 7, 7, 7;
  mesh.F.conservativeResize(mesh.F.rows() + 1, 3);
  mesh.F.row(mesh.F.rows() - 1) << static_cast<int>(n - 2), static_cast<int>(n - 1), static_cast<int>(n - 1);
  const TangentFrames frames = ComputeTangentFrames(mesh.V, mesh.F);
  EXPECT_TRUE(frames.normals.allFinite() && frames.basis_x.allFinite() && frames.basis_y.allFinite());
  for (int64_t v = n - 3; v < n; ++v) EXPECT_NEAR(frames.normals.row(v).norm(), 1, 1e-12);
}

TEST(GradientOperatorsTest, RecoverTheGradientOfALinearFunctionOnTheSphere) {
  const TriMesh sphere = MakeIcosphere(5);  // 10242 vertices
  const TangentFrames frames = ComputeTangentFrames(sphere.V, sphere.F);
  const GradientOperators grad = ComputeGradientOperators(sphere.V, sphere.F, frames);
  const Eigen::Vector3d a(0.3, -1.2, 0.7);
  const Eigen::VectorXd f = sphere.V * a;
  const Eigen::VectorXd gx = grad.grad_x * f, gy = grad.grad_y * f;
  double error = 0, norm = 0;
  for (int64_t v = 0; v < sphere.num_vertices(); ++v) {
    // The tangential gradient of a.x is a projected onto the tangent plane: components a.X, a.Y.
    const double ex = frames.basis_x.row(v).dot(a), ey = frames.basis_y.row(v).dot(a);
    error += (gx(v) - ex) * (gx(v) - ex) + (gy(v) - ey) * (gy(v) - ey);
    norm += ex * ex + ey * ey;
  }
  EXPECT_LT(std::sqrt(error / norm), 0.01);
}

TEST(GradientOperatorsTest, ExactOnAPlaneAndZeroForConstants) {
  const TriMesh grid = MakeGrid(12, 9, 3.0, 2.0);
  const TangentFrames frames = ComputeTangentFrames(grid.V, grid.F);
  GradientOptions options;
  options.regularization = 0;
  const GradientOperators grad = ComputeGradientOperators(grid.V, grid.F, frames, options);
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(grid.num_vertices());
  EXPECT_LT((grad.grad_x * ones).cwiseAbs().maxCoeff(), 1e-12);
  const Eigen::VectorXd f = 2.0 * grid.V.col(0) - 0.5 * grid.V.col(1);
  const Eigen::VectorXd gx = grad.grad_x * f, gy = grad.grad_y * f;
  for (int64_t v = 0; v < grid.num_vertices(); ++v) {
    const Eigen::RowVector3d g(2.0, -0.5, 0.0);
    EXPECT_NEAR(gx(v), g.dot(frames.basis_x.row(v)), 1e-9);
    EXPECT_NEAR(gy(v), g.dot(frames.basis_y.row(v)), 1e-9);
  }
}

}  // namespace
}  // namespace meshae
