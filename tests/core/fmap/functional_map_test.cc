#include "core/fmap/functional_map.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "absl/status/status.h"
#include "core/spectral/descriptors.h"
#include "fmap_test_shapes.h"

namespace meshae {
namespace {

TEST(SolveFunctionalMapTest, MuZeroIsLeastSquares) {
  const int ks = 12, kt = 10, d = 40;
  const Eigen::MatrixXd A = Eigen::MatrixXd::Random(ks, d), B = Eigen::MatrixXd::Random(kt, d);
  const Eigen::VectorXd ls = Eigen::VectorXd::LinSpaced(ks, 0, 5), lt = Eigen::VectorXd::LinSpaced(kt, 0, 4);
  FunctionalMapSolveOptions options;
  options.mu = 0;
  const Eigen::MatrixXd C = SolveFunctionalMap(A, B, ls, lt, options).value();
  ASSERT_EQ(C.rows(), kt);
  ASSERT_EQ(C.cols(), ks);
  // C A = B in the least-squares sense: A^T C^T = B^T.
  const Eigen::MatrixXd expected = A.transpose().colPivHouseholderQr().solve(B.transpose()).transpose();
  EXPECT_LT((C - expected).cwiseAbs().maxCoeff(), 1e-10);
}

TEST(SolveFunctionalMapTest, PenaltyPullsTowardsDiagonalStructure) {
  // With a huge mu, entries with a large mask vanish; the plain mask is zero where eigenvalues coincide.
  const int k = 8, d = 30;
  const Eigen::MatrixXd A = Eigen::MatrixXd::Random(k, d), B = Eigen::MatrixXd::Random(k, d);
  const Eigen::VectorXd evals = Eigen::VectorXd::LinSpaced(k, 0, 7);
  FunctionalMapSolveOptions options;
  options.mu = 1e8;
  const Eigen::MatrixXd C = SolveFunctionalMap(A, B, evals, evals, options).value();
  const Eigen::MatrixXd off = C - Eigen::MatrixXd(C.diagonal().asDiagonal());
  EXPECT_LT(off.cwiseAbs().maxCoeff(), 1e-5);
  options.mask = LaplacianMaskKind::kResolvent;
  const Eigen::MatrixXd Cr = SolveFunctionalMap(A, B, evals, evals, options).value();
  const Eigen::MatrixXd off_r = Cr - Eigen::MatrixXd(Cr.diagonal().asDiagonal());
  EXPECT_LT(off_r.cwiseAbs().maxCoeff(), 1e-4);
}

TEST(LaplacianCommutativityMaskTest, PlainAndResolventValues) {
  Eigen::VectorXd ls(2), lt(3);
  ls << 0, 4;
  lt << 0, 1, 16;
  const Eigen::MatrixXd plain = LaplacianCommutativityMask(ls, lt, LaplacianMaskKind::kPlain).value();
  ASSERT_EQ(plain.rows(), 3);
  ASSERT_EQ(plain.cols(), 2);
  EXPECT_DOUBLE_EQ(plain(2, 1), 144.0);
  EXPECT_DOUBLE_EQ(plain(1, 0), 1.0);
  const Eigen::MatrixXd res = LaplacianCommutativityMask(ls, lt, LaplacianMaskKind::kResolvent).value();
  // Joint max 16: g_s = {0, 0.5}, g_t = {0, 0.25, 1}.
  auto re = [](double g) { return g / (g * g + 1); };
  auto im = [](double g) { return 1 / (g * g + 1); };
  const double expected = std::pow(re(1) - re(0.5), 2) + std::pow(im(1) - im(0.5), 2);
  EXPECT_NEAR(res(2, 1), expected, 1e-15);
  EXPECT_DOUBLE_EQ(res(0, 0), 0.0);
}

TEST(SolveFunctionalMapTest, BadSizesAreInvalidArgument) {
  const Eigen::MatrixXd A = Eigen::MatrixXd::Random(5, 20), B = Eigen::MatrixXd::Random(4, 20);
  const Eigen::VectorXd l5 = Eigen::VectorXd::LinSpaced(5, 0, 1), l4 = Eigen::VectorXd::LinSpaced(4, 0, 1);
  EXPECT_TRUE(SolveFunctionalMap(A, B, l5, l4).ok());
  EXPECT_EQ(SolveFunctionalMap(A, B, l4, l4).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SolveFunctionalMap(A, B, l5, l5).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SolveFunctionalMap(A, Eigen::MatrixXd::Random(4, 19), l5, l4).status().code(),
            absl::StatusCode::kInvalidArgument);
  FunctionalMapSolveOptions negative;
  negative.mu = -1;
  EXPECT_EQ(SolveFunctionalMap(A, B, l5, l4, negative).status().code(), absl::StatusCode::kInvalidArgument);
  // mu = 0 with fewer descriptors than basis functions: singular.
  FunctionalMapSolveOptions zero;
  zero.mu = 0;
  EXPECT_EQ(SolveFunctionalMap(Eigen::MatrixXd::Random(5, 3), Eigen::MatrixXd::Random(4, 3), l5, l4, zero)
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
  Eigen::VectorXd bad = l5;
  bad[2] = -1;
  EXPECT_EQ(SolveFunctionalMap(A, B, bad, l4).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(FunctionalMapFromDescriptorsTest, ShapeToItselfIsNearlyIdentity) {
  const SpectralTestShape s = MakeSpectralTestShape(RandomPose(ShapeCategory::kQuadruped, 3), 1200, 5, 24);
  const Eigen::MatrixXd wks = WaveKernelSignature(s.ops.evals, s.ops.evecs, s.ops.mass).value();
  FunctionalMapSolveOptions options;
  options.mu = 1e-3;
  const Eigen::MatrixXd C = FunctionalMapFromDescriptors(s.ops, wks, s.ops, wks, 20, 20, options).value();
  EXPECT_LT((C - Eigen::MatrixXd::Identity(20, 20)).norm(), 1e-6);
  EXPECT_EQ(FunctionalMapFromDescriptors(s.ops, wks, s.ops, wks, 25, 20, options).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FunctionalMapFromDescriptors(s.ops, wks.topRows(10), s.ops, wks, 20, 20, options).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace meshae
