#include "core/spectral/descriptors.h"

#include <gtest/gtest.h>

#include "core/mesh/normalization.h"
#include "core/spectral/eigensolver.h"
#include "core/spectral/laplacian.h"
#include "tests/core/spectral/test_shapes.h"

namespace meshae {
namespace {

struct Spectrum {
  LaplacianAndMass lm;
  EigenBasis basis;
};

Spectrum SpectrumOf(const TriMesh& mesh, int k) {
  Spectrum s;
  s.lm = CotanLaplacian(mesh.V, mesh.F);
  EigensolverOptions options;
  options.k = k;
  s.basis = SolveGeneralizedEigenproblem(s.lm, options).value();
  return s;
}

TEST(DescriptorsTest, InvariantUnderRigidMotion) {
  TriMesh mesh = testing::MakeLumpyEllipsoid(3);
  ASSERT_TRUE(NormalizeArea(mesh).ok());
  TriMesh moved = mesh;
  moved.V = testing::RigidMotion(mesh.V, 1.1, {0.3, -1, 0.5}, {4, -2, 7});
  const Spectrum a = SpectrumOf(mesh, 50), b = SpectrumOf(moved, 50);
  const Eigen::MatrixXd hks_a = HeatKernelSignature(a.basis.values, a.basis.vectors, a.lm.M).value();
  const Eigen::MatrixXd hks_b = HeatKernelSignature(b.basis.values, b.basis.vectors, b.lm.M).value();
  const Eigen::MatrixXd wks_a = WaveKernelSignature(a.basis.values, a.basis.vectors, a.lm.M).value();
  const Eigen::MatrixXd wks_b = WaveKernelSignature(b.basis.values, b.basis.vectors, b.lm.M).value();
  EXPECT_EQ(hks_a.cols(), 16);
  EXPECT_EQ(wks_a.cols(), 100);
  EXPECT_LT((hks_a - hks_b).cwiseAbs().maxCoeff(), 1e-6 * hks_a.cwiseAbs().maxCoeff());
  EXPECT_LT((wks_a - wks_b).cwiseAbs().maxCoeff(), 1e-6 * wks_a.cwiseAbs().maxCoeff());
}

TEST(DescriptorsTest, ColumnsHaveUnitSurfaceNormAndArePositive) {
  const TriMesh mesh = testing::MakeLumpyEllipsoid(3);
  const Spectrum s = SpectrumOf(mesh, 40);
  for (const Eigen::MatrixXd& d : {HeatKernelSignature(s.basis.values, s.basis.vectors, s.lm.M).value(),
                                   WaveKernelSignature(s.basis.values, s.basis.vectors, s.lm.M).value()}) {
    EXPECT_GE(d.minCoeff(), 0.0);
    for (Eigen::Index c = 0; c < d.cols(); ++c) {
      EXPECT_NEAR((d.col(c).array().square() * s.lm.M.array()).sum(), 1.0, 1e-9) << c;
    }
  }
}

TEST(DescriptorsTest, DistinguishesPointsOfAnAsymmetricShape) {
  // The tip of the long axis and a point on the flat side must have clearly different signatures.
  const TriMesh mesh = testing::MakeLumpyEllipsoid(3);
  const Spectrum s = SpectrumOf(mesh, 50);
  const Eigen::MatrixXd wks = WaveKernelSignature(s.basis.values, s.basis.vectors, s.lm.M).value();
  Eigen::Index tip, side;
  mesh.V.col(0).maxCoeff(&tip);
  mesh.V.col(2).maxCoeff(&side);
  EXPECT_GT((wks.row(tip) - wks.row(side)).norm(), 0.2 * wks.row(tip).norm());
}

TEST(DescriptorsTest, RejectsInconsistentInputs) {
  const Eigen::VectorXd values = Eigen::VectorXd::LinSpaced(5, 0, 4);
  const Eigen::MatrixXd vectors = Eigen::MatrixXd::Random(10, 4);
  const Eigen::VectorXd mass = Eigen::VectorXd::Ones(10);
  EXPECT_EQ(HeatKernelSignature(values, vectors, mass).status().code(), absl::StatusCode::kInvalidArgument);
  const Eigen::VectorXd zeros = Eigen::VectorXd::Zero(4);
  EXPECT_EQ(WaveKernelSignature(zeros, vectors, mass).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace meshae
