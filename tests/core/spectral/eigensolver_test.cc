#include "core/spectral/eigensolver.h"

#include <cmath>
#include <cstdlib>

#include <gtest/gtest.h>

#include "core/mesh/primitives.h"

namespace meshae {
namespace {

class UnitSphereSpectrumTest : public ::testing::TestWithParam<SparseFactorization> {};

// The Laplace-Beltrami spectrum of the unit sphere: l (l + 1) with multiplicity 2l + 1.
TEST_P(UnitSphereSpectrumTest, First36EigenvaluesMatchAnalyticWithin1Percent) {
  const TriMesh sphere = MakeIcosphere(5);  // 10242 vertices
  ASSERT_EQ(sphere.num_vertices(), 10242);
  const LaplacianAndMass lm = CotanLaplacian(sphere.V, sphere.F);
  EigensolverOptions options;
  options.k = 40;
  options.factorization = GetParam();
  absl::StatusOr<EigenBasis> basis = SolveGeneralizedEigenproblem(lm, options);
  ASSERT_TRUE(basis.ok()) << basis.status();
  EXPECT_NEAR(basis->values(0), 0.0, 1e-8);
  int index = 1;
  for (int l = 1; l <= 5; ++l) {
    const double expected = l * (l + 1.0);
    for (int m = 0; m < 2 * l + 1; ++m, ++index) {
      EXPECT_NEAR(basis->values(index), expected, 0.01 * expected) << "eigenvalue " << index << " (l = " << l << ")";
    }
  }
  // The next eigenvalue starts the l = 6 cluster: the multiplicities above are exact, not merely plausible.
  EXPECT_NEAR(basis->values(36), 42.0, 0.42);
  EXPECT_LT(OrthonormalityError(basis->vectors, lm.M), 1e-8);
}

INSTANTIATE_TEST_SUITE_P(Factorizations, UnitSphereSpectrumTest,
                         ::testing::Values(SparseFactorization::kCholmodSupernodal,
                                           SparseFactorization::kEigenSimplicialLdlt));

TEST(EigensolverTest, ResidualsAreSmall) {
  const TriMesh sphere = MakeIcosphere(4);
  const LaplacianAndMass lm = CotanLaplacian(sphere.V, sphere.F);
  EigensolverOptions options;
  options.k = 64;
  absl::StatusOr<EigenBasis> basis = SolveGeneralizedEigenproblem(lm, options);
  ASSERT_TRUE(basis.ok()) << basis.status();
  const Eigen::MatrixXd residual =
      lm.L * basis->vectors - lm.M.asDiagonal() * basis->vectors * basis->values.asDiagonal();
  const Eigen::MatrixXd scaled = lm.M.cwiseSqrt().cwiseInverse().asDiagonal() * residual;
  for (int c = 0; c < options.k; ++c) EXPECT_LT(scaled.col(c).norm(), 1e-6 * (1 + basis->values(c))) << c;
  for (int c = 1; c < options.k; ++c) EXPECT_LE(basis->values(c - 1), basis->values(c));
}

TEST(EigensolverTest, SignsAreDeterministic) {
  const TriMesh sphere = MakeIcosphere(3);
  const LaplacianAndMass lm = CotanLaplacian(sphere.V, sphere.F);
  EigensolverOptions options;
  options.k = 20;
  options.dense_threshold = 0;
  absl::StatusOr<EigenBasis> basis = SolveGeneralizedEigenproblem(lm, options);
  ASSERT_TRUE(basis.ok()) << basis.status();
  for (int c = 0; c < options.k; ++c) {
    Eigen::Index arg;
    basis->vectors.col(c).cwiseAbs().maxCoeff(&arg);
    EXPECT_GT(basis->vectors(arg, c), 0) << c;
  }
}

TEST(EigensolverTest, SeveralComponentsGiveOneZeroEigenvalueEach) {
  const TriMesh two = ConcatenateMeshes(MakeIcosphere(3), MakeIcosphere(3, 2.0));
  const LaplacianAndMass lm = CotanLaplacian(two.V, two.F);
  EigensolverOptions options;
  options.k = 10;
  options.dense_threshold = 0;
  absl::StatusOr<EigenBasis> basis = SolveGeneralizedEigenproblem(lm, options);
  ASSERT_TRUE(basis.ok()) << basis.status();
  EXPECT_NEAR(basis->values(0), 0.0, 1e-8);
  EXPECT_NEAR(basis->values(1), 0.0, 1e-8);
  EXPECT_GT(basis->values(2), 0.4);  // sphere of radius 2: first nonzero is 2 / 4 = 0.5
  EXPECT_LT(OrthonormalityError(basis->vectors, lm.M), 1e-8);
}

TEST(EigensolverTest, BoundaryGivesNeumannSpectrumOfASquare) {
  // Unit square with free (Neumann) boundary: eigenvalues pi^2 (m^2 + n^2): 0, pi^2, pi^2, 2 pi^2, 4 pi^2 ...
  const TriMesh grid = MakeGrid(60, 60);
  const LaplacianAndMass lm = CotanLaplacian(grid.V, grid.F);
  EigensolverOptions options;
  options.k = 6;
  absl::StatusOr<EigenBasis> basis = SolveGeneralizedEigenproblem(lm, options);
  ASSERT_TRUE(basis.ok()) << basis.status();
  const double pi2 = M_PI * M_PI;
  const double expected[6] = {0, pi2, pi2, 2 * pi2, 4 * pi2, 4 * pi2};
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(basis->values(i), expected[i], 0.01 * expected[i] + 1e-8) << i;
}

TEST(EigensolverTest, DenseAndLanczosAgree) {
  // Jittered so that no eigenvalue is exactly repeated: single-vector Lanczos (like ARPACK) may miss copies of an
  // exactly repeated eigenvalue, which only perfectly symmetric meshes have.
  TriMesh sphere = MakeIcosphere(3);  // 642 vertices
  std::srand(7);
  for (int64_t v = 0; v < sphere.num_vertices(); ++v) sphere.V.row(v) *= 1.0 + 0.02 * (std::rand() / double(RAND_MAX) - 0.5);
  const LaplacianAndMass lm = CotanLaplacian(sphere.V, sphere.F);
  EigensolverOptions lanczos, dense;
  lanczos.k = dense.k = 16;
  lanczos.dense_threshold = 0;
  dense.dense_threshold = 100000;
  absl::StatusOr<EigenBasis> a = SolveGeneralizedEigenproblem(lm, lanczos);
  absl::StatusOr<EigenBasis> b = SolveGeneralizedEigenproblem(lm, dense);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_TRUE(b->dense);
  EXPECT_FALSE(a->dense);
  EXPECT_LT((a->values - b->values).cwiseAbs().maxCoeff(), 1e-8);
}

TEST(EigensolverTest, RejectsBadRequests) {
  const TriMesh sphere = MakeIcosphere(1);
  const LaplacianAndMass lm = CotanLaplacian(sphere.V, sphere.F);
  EigensolverOptions options;
  options.k = 1000;
  absl::StatusOr<EigenBasis> basis = SolveGeneralizedEigenproblem(lm, options);
  EXPECT_EQ(basis.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(basis.status().message().find("1000"), std::string::npos);
  options.k = 0;
  EXPECT_FALSE(SolveGeneralizedEigenproblem(lm, options).ok());
}

}  // namespace
}  // namespace meshae

namespace meshae {
namespace {

TEST(EigensolverTest, SpectrumSlicingAgreesWithSingleShift) {
  TriMesh sphere = MakeIcosphere(4);  // 2562 vertices
  std::srand(11);
  for (int64_t v = 0; v < sphere.num_vertices(); ++v) sphere.V.row(v) *= 1.0 + 0.03 * (std::rand() / double(RAND_MAX) - 0.5);
  const LaplacianAndMass lm = CotanLaplacian(sphere.V, sphere.F);
  EigensolverOptions sliced, single;
  sliced.k = single.k = 100;
  sliced.slice_size = 20;
  single.slice_size = 0;
  absl::StatusOr<EigenBasis> a = SolveGeneralizedEigenproblem(lm, sliced);
  absl::StatusOr<EigenBasis> b = SolveGeneralizedEigenproblem(lm, single);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_GT(a->slices, 1);
  EXPECT_TRUE(a->count_verified);
  EXPECT_EQ(b->slices, 1);
  EXPECT_LT((a->values - b->values).cwiseAbs().maxCoeff(), 1e-7 * b->values.maxCoeff());
  EXPECT_LT(OrthonormalityError(a->vectors, lm.M), 1e-8);
  // Same eigenvectors up to sign: |phi_a^T M phi_b| = 1 for each (eigenvalues are simple after the jitter).
  const Eigen::MatrixXd overlap = a->vectors.transpose() * lm.M.asDiagonal() * b->vectors;
  for (int c = 0; c < 100; ++c) EXPECT_NEAR(std::abs(overlap(c, c)), 1.0, 1e-6) << c;
}

}  // namespace
}  // namespace meshae
