#include "core/fmap/latent_basis.h"

#include <cstdio>
#include <memory>
#include <numeric>
#include <random>

#include <Eigen/QR>
#include <gtest/gtest.h>

#include "absl/status/status.h"
#include "core/fmap/map_network.h"
#include "fmap_test_shapes.h"

namespace meshae {
namespace {

std::vector<MapNetworkShape> Views(const std::vector<SpectralTestShape>& shapes) {
  std::vector<MapNetworkShape> views;
  for (const SpectralTestShape& s : shapes) views.push_back({&s.ops.evecs, &s.ops.mass});
  return views;
}

std::vector<Eigen::VectorXd> Eigenvalues(const std::vector<SpectralTestShape>& shapes) {
  std::vector<Eigen::VectorXd> values;
  for (const SpectralTestShape& s : shapes) values.push_back(s.ops.evals);
  return values;
}

// One category, template 0: ring over the rest plus the star.
std::vector<MapNetworkEdge> RingAndStar(int n) { return BuildMapNetworkEdges(std::vector<int>(n, 0), {0}).value(); }

MapNetwork GroundTruthNetwork(const std::vector<SpectralTestShape>& shapes, int k) {
  const PointMapProvider maps = [&](const MapNetworkEdge& e) -> absl::StatusOr<std::vector<int>> {
    absl::StatusOr<GroundTruthMap> gt = GroundTruthCorrespondence(shapes[e.source].shape, shapes[e.target].shape);
    if (!gt.ok()) return gt.status();
    return gt->target_to_source;
  };
  return MapNetwork::FromPointMaps(Views(shapes), RingAndStar(static_cast<int>(shapes.size())), k, maps).value();
}

double ConstraintError(const ConsistentLatentBasis& clb) {
  const int k = static_cast<int>(clb.Y[0].cols());
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(k, k);
  for (const Eigen::MatrixXd& Y : clb.Y) gram += Y.transpose() * Y;
  return (gram - static_cast<double>(clb.Y.size()) * Eigen::MatrixXd::Identity(k, k)).cwiseAbs().maxCoeff();
}

constexpr int kEig = 24;

class LatentBasisTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // Four copies of one mesh (identity maps), and five independent tessellations of one pose.
    copies_ = new std::vector<SpectralTestShape>(4, MakeSpectralTestShape(RandomPose(ShapeCategory::kWorm, 5), 900, 1, kEig));
    tessellations_ = new std::vector<SpectralTestShape>();
    for (int i = 0; i < 5; ++i) {
      tessellations_->push_back(MakeSpectralTestShape(RandomPose(ShapeCategory::kWorm, 5), 1400 + 150 * i, 10 + i, kEig));
    }
  }
  static void TearDownTestSuite() {
    delete copies_;
    delete tessellations_;
  }
  static std::vector<SpectralTestShape>* copies_;
  static std::vector<SpectralTestShape>* tessellations_;
};
std::vector<SpectralTestShape>* LatentBasisTest::copies_ = nullptr;
std::vector<SpectralTestShape>* LatentBasisTest::tessellations_ = nullptr;

TEST_F(LatentBasisTest, IdenticalShapesWithIdentityMapsGiveEqualBases) {
  const std::vector<SpectralTestShape>& shapes = *copies_;
  const int k1 = 12;
  const PointMapProvider identity = [&](const MapNetworkEdge& e) -> absl::StatusOr<std::vector<int>> {
    std::vector<int> id(shapes[e.target].ops.num_vertices());
    std::iota(id.begin(), id.end(), 0);
    return id;
  };
  const MapNetwork net = MapNetwork::FromPointMaps(Views(shapes), RingAndStar(4), k1, identity).value();
  for (int threshold : {1500, 0}) {  // dense, and the sparse path (which must notice the k1-fold eigenvalue 0)
    for (int k2 : {7, k1}) {
      LatentBasisOptions options;
      options.k1 = k1;
      options.k2 = k2;
      options.dense_threshold = threshold;
      const ConsistentLatentBasis clb = SolveConsistentLatentBasis(net, options).value();
      EXPECT_LT(ConstraintError(clb), 1e-10);
      EXPECT_LT(clb.w_eigenvalues.cwiseAbs().maxCoeff(), 1e-10);
      if (threshold == 0) std::printf("sparse path, k2 = %d: solved %s\n", k2, clb.dense ? "by the dense fallback" : "by Lanczos");
      const CanonicalLatentBasis cclb = SolveCanonicalLatentBasis(clb, Eigenvalues(shapes), k2).value();
      for (int i = 1; i < 4; ++i) {
        EXPECT_LT((cclb.Ytilde[i] - cclb.Ytilde[0]).cwiseAbs().maxCoeff(), 1e-8) << "shape " << i;
      }
      EXPECT_LT(LatentBasisConsistencyError(net, cclb.Ytilde).value(), 1e-8);
      if (k2 == k1) {
        // Nothing to truncate: E = n Lambda, so the limit spectrum is the shape's own and Ytilde = I (signs fixed).
        EXPECT_LT((cclb.limit_eigenvalues.tail(k1 - 1) - shapes[0].ops.evals.segment(1, k1 - 1)).cwiseAbs().maxCoeff(),
                  1e-8);
        EXPECT_LT((cclb.Ytilde[0].cwiseAbs() - Eigen::MatrixXd::Identity(k1, k1)).cwiseAbs().maxCoeff(), 1e-6);
      }
    }
  }
}

// Five tessellations of one pose with ground-truth maps. With k2 = k1 nothing is truncated and E is (up to map
// error) n Q^T Lambda Q, so the limit spectrum is the collection's mean spectrum and close to the template's.
// With k2 < k1 the CLB keeps the k2 most consistent directions, which for near-perfect maps are not exactly the
// k2 lowest frequencies, so the limit eigenvalues are Ritz values of a mixed subspace: above the template's
// (measured at k1 = 20, k2 = 12: docs/results.md, "Figures recorded from earlier measurements"), hence the looser
// bound.
TEST_F(LatentBasisTest, LimitSpectrumOfNearIsometricCollectionApproachesTemplate) {
  const std::vector<SpectralTestShape>& shapes = *tessellations_;
  struct Case {
    int k1, k2;
    double template_tolerance;
  };
  for (const Case& c : {Case{12, 12, 0.01}, Case{20, 12, 0.3}}) {
    const MapNetwork net = GroundTruthNetwork(shapes, c.k1);
    LatentBasisOptions options;
    options.k1 = c.k1;
    options.k2 = c.k2;
    const ConsistentLatentBasis dense = SolveConsistentLatentBasis(net, options).value();
    EXPECT_TRUE(dense.dense);
    options.dense_threshold = 0;
    const ConsistentLatentBasis sparse = SolveConsistentLatentBasis(net, options).value();
    EXPECT_FALSE(sparse.dense);
    EXPECT_LT((sparse.w_eigenvalues - dense.w_eigenvalues).cwiseAbs().maxCoeff(), 1e-8);
    EXPECT_LT(ConstraintError(sparse), 1e-10);
    EXPECT_LT(ConstraintError(dense), 1e-10);

    const CanonicalLatentBasis cclb = SolveCanonicalLatentBasis(sparse, Eigenvalues(shapes), c.k2).value();
    const Eigen::VectorXd& lambda_t = shapes[0].ops.evals;
    double worst = 0, worst_mean = 0;
    std::printf("k1 = %d, k2 = %d\n", c.k1, c.k2);
    for (int m = 1; m < c.k2; ++m) {
      double mean = 0;
      for (const SpectralTestShape& sh : shapes) mean += sh.ops.evals[m] / shapes.size();
      const double rel = std::abs(cclb.limit_eigenvalues[m] - lambda_t[m]) / lambda_t[m];
      std::printf("  limit eigenvalue %2d: %10.5f template %10.5f collection mean %10.5f relative error %.4f\n", m,
                  cclb.limit_eigenvalues[m], lambda_t[m], mean, rel);
      worst = std::max(worst, rel);
      worst_mean = std::max(worst_mean, std::abs(cclb.limit_eigenvalues[m] - mean) / mean);
    }
    std::printf("  worst relative error: template %.4f, collection mean %.4f\n", worst, worst_mean);
    EXPECT_LT(worst, c.template_tolerance) << "k1 " << c.k1 << " k2 " << c.k2;
    if (c.k2 == c.k1) EXPECT_LT(worst_mean, 1e-3);
    EXPECT_EQ(cclb.limit_eigenvalues[0], 0.0);

    const double consistency = LatentBasisConsistencyError(net, cclb.Ytilde).value();
    std::printf("  consistency error: CCLB %.4g, CLB %.4g\n", consistency,
                LatentBasisConsistencyError(net, sparse.Y).value());
    EXPECT_LT(consistency, 0.05);

    // A shape's basis from its map to the template is close to the one the network gave it.
    const int e = net.FindEdge(0, 3).value();
    const Eigen::MatrixXd from_template = ShapeBasisFromTemplate(net.map(e), cclb.Ytilde[0]).value();
    EXPECT_LT((from_template - cclb.Ytilde[3]).norm() / cclb.Ytilde[3].norm(), 0.05);
  }
}

TEST_F(LatentBasisTest, GlobalPoolingLemma) {
  // k1 = k2 = 1 on area-normalised meshes: z = pinv(Ytilde_s) Phi_s[:, :1]^T M_s F_s is +/- the mass-weighted
  // mean of F_s, with one sign for the whole collection. Different poses so the shapes really differ.
  std::vector<SpectralTestShape> shapes;
  for (int i = 0; i < 4; ++i) shapes.push_back(MakeSpectralTestShape(RandomPose(ShapeCategory::kStar, 20 + i), 700 + 100 * i, 30 + i, 4));
  const MapNetwork net = GroundTruthNetwork(shapes, 1);
  LatentBasisOptions options;
  options.k1 = options.k2 = 1;
  const ConsistentLatentBasis clb = SolveConsistentLatentBasis(net, options).value();
  const CanonicalLatentBasis cclb = SolveCanonicalLatentBasis(clb, Eigenvalues(shapes), 1).value();
  int sign = 0;
  for (size_t s = 0; s < shapes.size(); ++s) {
    const MeshOperators& ops = shapes[s].ops;
    const Eigen::MatrixXd& F = shapes[s].shape.mesh.V;  // xyz as features, #V by 3
    Eigen::MatrixXd features(F.rows(), 4);
    features << F, F.col(0).array().square() + 1.0;  // a column with a non-zero mean too
    const Eigen::MatrixXd pinv = cclb.Ytilde[s].completeOrthogonalDecomposition().pseudoInverse();
    const Eigen::MatrixXd z = pinv * (ops.evecs.leftCols(1).transpose() * ops.mass.asDiagonal() * features);
    const Eigen::RowVectorXd mean = (ops.mass.transpose() * features) / ops.mass.sum();
    const int this_sign = z(0, 3) * mean(3) > 0 ? 1 : -1;
    if (s == 0) sign = this_sign;
    EXPECT_EQ(this_sign, sign) << "shape " << s;
    EXPECT_LT((z.row(0) - this_sign * mean).cwiseAbs().maxCoeff(), 1e-6) << "shape " << s;
  }
}

TEST_F(LatentBasisTest, BadSizesAndGraphs) {
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(3, 3);
  const MapNetwork net = MapNetwork::FromFunctionalMaps(2, {{0, 1}, {1, 0}}, {I, I}, 3).value();
  LatentBasisOptions options;
  options.k1 = 4;
  EXPECT_EQ(SolveConsistentLatentBasis(net, options).status().code(), absl::StatusCode::kInvalidArgument);
  options.k1 = 3;
  options.k2 = 4;
  EXPECT_EQ(SolveConsistentLatentBasis(net, options).status().code(), absl::StatusCode::kInvalidArgument);
  options.k2 = 2;
  const ConsistentLatentBasis clb = SolveConsistentLatentBasis(net, options).value();
  const std::vector<Eigen::VectorXd> evals(2, Eigen::VectorXd::LinSpaced(3, 0, 2));
  EXPECT_EQ(SolveCanonicalLatentBasis(clb, evals, 4).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SolveCanonicalLatentBasis(clb, evals, 0).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SolveCanonicalLatentBasis(clb, {evals[0]}, 2).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SolveCanonicalLatentBasis(clb, {evals[0], Eigen::VectorXd::Zero(2)}, 2).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(SolveCanonicalLatentBasis(clb, evals, 2).ok());
  const LatentBasis both = ComputeLatentBasis(net, evals, options).value();
  EXPECT_EQ(both.cclb.Ytilde.size(), 2u);
  EXPECT_LT(both.consistency_error, 1e-10);  // C = I both ways: perfectly consistent

  const MapNetwork split = MapNetwork::FromFunctionalMaps(3, {{0, 1}, {1, 0}}, {I, I}, 3).value();
  const absl::Status s = SolveConsistentLatentBasis(split, options).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("disconnected"), std::string::npos) << s;

  EXPECT_EQ(ShapeBasisFromTemplate(Eigen::MatrixXd::Identity(3, 4), Eigen::MatrixXd::Identity(3, 2)).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(LatentBasisConsistencyError(net, {I}).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace meshae
