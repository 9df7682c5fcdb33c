#include "core/spectral/eigensolver.h"

#include <cmath>
#include <cstdlib>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "core/mesh/primitives.h"

namespace meshae {
namespace {

struct SolverVariant {
  const char* name;
  bool block_lanczos;
  int slice_size;
  SparseFactorization factorization;
};

class UnitSphereSpectrumTest : public ::testing::TestWithParam<SolverVariant> {};

// The Laplace-Beltrami spectrum of the unit sphere: l (l + 1) with multiplicity 2l + 1.
TEST_P(UnitSphereSpectrumTest, First36EigenvaluesMatchAnalyticWithin1Percent) {
  const TriMesh sphere = MakeIcosphere(5);  // 10242 vertices
  ASSERT_EQ(sphere.num_vertices(), 10242);
  const LaplacianAndMass lm = CotanLaplacian(sphere.V, sphere.F);
  EigensolverOptions options;
  options.k = 40;
  options.block_lanczos = GetParam().block_lanczos;
  options.slice_size = GetParam().slice_size;
  options.factorization = GetParam().factorization;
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
  // An eigenvalue repeated more often than the block size (here up to 11 copies) can lose copies in block
  // Lanczos: the inertia check must notice and hand over to Spectra, so whatever ran, the answer is verified or
  // came from the fallback.
  if (basis->block_lanczos) EXPECT_TRUE(basis->count_verified);
}

// The sphere's exactly repeated eigenvalues are the hard case for Lanczos methods: every method must find them.
INSTANTIATE_TEST_SUITE_P(
    Methods, UnitSphereSpectrumTest,
    ::testing::Values(SolverVariant{"BlockLanczos", true, 0, SparseFactorization::kEigenSimplicialLdlt},
                      SolverVariant{"SpectraCholmod", false, 0, SparseFactorization::kCholmodSupernodal},
                      SolverVariant{"SpectraEigenLdlt", false, 0, SparseFactorization::kEigenSimplicialLdlt},
                      SolverVariant{"Sliced", false, 16, SparseFactorization::kEigenSimplicialLdlt}),
    [](const ::testing::TestParamInfo<SolverVariant>& info) { return std::string(info.param.name); });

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

#include "core/spectral/eigensolver_gemm.h"
#include "core/spectral/eigensolver_ldlt.h"

namespace meshae {
namespace {

TEST(EigensolverTest, BlockLanczosAgreesWithSpectra) {
  TriMesh sphere = MakeIcosphere(4);  // 2562 vertices
  std::srand(13);
  for (int64_t v = 0; v < sphere.num_vertices(); ++v) sphere.V.row(v) *= 1.0 + 0.03 * (std::rand() / double(RAND_MAX) - 0.5);
  const LaplacianAndMass lm = CotanLaplacian(sphere.V, sphere.F);
  EigensolverOptions block, spectra;
  block.k = spectra.k = 100;
  spectra.block_lanczos = false;
  absl::StatusOr<EigenBasis> a = SolveGeneralizedEigenproblem(lm, block);
  absl::StatusOr<EigenBasis> b = SolveGeneralizedEigenproblem(lm, spectra);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_TRUE(a->block_lanczos);
  EXPECT_TRUE(a->count_verified);
  EXPECT_FALSE(b->block_lanczos);
  EXPECT_LT((a->values - b->values).cwiseAbs().maxCoeff(), 1e-8 * b->values.maxCoeff());
  EXPECT_LT(OrthonormalityError(a->vectors, lm.M), 1e-8);
  const Eigen::MatrixXd overlap = a->vectors.transpose() * lm.M.asDiagonal() * b->vectors;
  for (int c = 0; c < 100; ++c) EXPECT_NEAR(std::abs(overlap(c, c)), 1.0, 1e-6) << c;
  // Without the AVX-512 kernels (plain dgemm) the same pairs come out.
  GemmForceBlas(true);
  absl::StatusOr<EigenBasis> c = SolveGeneralizedEigenproblem(lm, block);
  GemmForceBlas(false);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_LT((c->values - b->values).cwiseAbs().maxCoeff(), 1e-8 * b->values.maxCoeff());
}

TEST(EigensolverTest, GemmKernelsMatchEigen) {
  std::srand(3);
  for (int n : {1, 7, 1003}) {
    for (int p : {1, 5, 37}) {
      for (int b : {1, 4, 13}) {
        const Eigen::MatrixXd A = Eigen::MatrixXd::Random(n, p);
        const Eigen::MatrixXd B = Eigen::MatrixXd::Random(n, b);
        const Eigen::MatrixXd S = Eigen::MatrixXd::Random(p, b);
        const Eigen::MatrixXd C0 = Eigen::MatrixXd::Random(n, b);
        for (bool blas : {false, true}) {
          GemmForceBlas(blas);
          for (int threads : {1, 2}) {
            Eigen::MatrixXd tn(p, b);
            GemmTN(A, B, tn, threads);
            EXPECT_LT((tn - A.transpose() * B).cwiseAbs().maxCoeff(), 1e-12 * (1 + n)) << n << " " << p << " " << b;
            Eigen::MatrixXd nn = C0;
            GemmNN(-0.5, A, S, 2.0, nn, threads);
            EXPECT_LT((nn - (2.0 * C0 - 0.5 * A * S)).cwiseAbs().maxCoeff(), 1e-12 * (1 + p)) << n << " " << p;
            Eigen::MatrixXd zero_beta = Eigen::MatrixXd::Constant(n, b, std::nan(""));
            GemmNN(1.0, A, S, 0.0, zero_beta, threads);
            EXPECT_LT((zero_beta - A * S).cwiseAbs().maxCoeff(), 1e-12 * (1 + p));
          }
        }
        GemmForceBlas(false);
      }
    }
  }
}

TEST(EigensolverTest, SparseLdltSolvesAndCountsInertia) {
  const TriMesh sphere = MakeIcosphere(2);  // 162 vertices: dense reference is cheap
  const LaplacianAndMass lm = CotanLaplacian(sphere.V, sphere.F);
  const Eigen::Index n = lm.M.size();
  const Eigen::VectorXd isq = lm.M.cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd A = isq.asDiagonal() * Eigen::MatrixXd(lm.L) * isq.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (A + A.transpose()));
  SparseLdlt ldlt;
  for (double tau : {-0.5, 1.0, 3.0, 7.0, 15.0}) {
    SparseMatrixD K = lm.L;
    for (Eigen::Index i = 0; i < n; ++i) K.coeffRef(i, i) -= tau * lm.M(i);
    ASSERT_TRUE(ldlt.Factor(K)) << tau;
    EXPECT_EQ(ldlt.negative_pivots(), (es.eigenvalues().array() < tau).count()) << tau;
    for (int cols : {1, 5, 8, 21}) {
      const Eigen::MatrixXd B = Eigen::MatrixXd::Random(n, cols);
      Eigen::MatrixXd X = B;
      ldlt.Solve(X, 2);
      EXPECT_LT((Eigen::MatrixXd(K) * X - B).cwiseAbs().maxCoeff(), 1e-8 * (1 + X.cwiseAbs().maxCoeff())) << tau;
    }
  }
}

}  // namespace
}  // namespace meshae

namespace meshae {
namespace {

// The cancel check is consulted inside the Lanczos iterations (not only before and after the solve), in both the
// block and the Spectra modes, and its status ends the solve.
TEST(EigensolverTest, CancellationReachesTheLanczosIterations) {
  const TriMesh sphere = MakeIcosphere(4);  // 2562 vertices: Lanczos, not dense
  const LaplacianAndMass lm = CotanLaplacian(sphere.V, sphere.F);
  for (const bool block : {true, false}) {
    SCOPED_TRACE(block ? "block Lanczos" : "Spectra");
    EigensolverOptions options;
    options.k = 32;
    options.block_lanczos = block;
    int consulted = 0;
    options.cancel = [&consulted]() { return ++consulted > 5 ? absl::DeadlineExceededError("deadline") : absl::OkStatus(); };
    const absl::StatusOr<EigenBasis> cancelled = SolveGeneralizedEigenproblem(lm, options);
    EXPECT_TRUE(absl::IsDeadlineExceeded(cancelled.status())) << cancelled.status();
    EXPECT_EQ(consulted, 6);  // it stopped at the first refusal: no fallback mode ran after it

    int calls = 0;
    options.cancel = [&calls]() {
      ++calls;
      return absl::OkStatus();
    };
    const absl::StatusOr<EigenBasis> full = SolveGeneralizedEigenproblem(lm, options);
    ASSERT_TRUE(full.ok()) << full.status();
    EXPECT_GT(calls, 20) << "consulted once per Lanczos step, " << full->operator_applications << " steps";
  }
}

}  // namespace
}  // namespace meshae
