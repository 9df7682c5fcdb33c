#include "core/fmap/linear_codec.h"

#include <cstdio>
#include <vector>

#include <Eigen/QR>
#include <gtest/gtest.h>

#include "absl/status/status.h"
#include "core/fmap/latent_basis.h"
#include "core/fmap/map_conversion.h"
#include "core/fmap/map_network.h"
#include "core/fmap/spectral_pooling.h"
#include "fmap_test_shapes.h"

namespace meshae {
namespace {

constexpr int kEig = 40;
constexpr int kNetworkShapes = 5;  // shape 0 is the template; shapes kNetworkShapes.. are held out

class LinearCodecTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    shapes_ = new std::vector<SpectralTestShape>();
    for (int i = 0; i < kNetworkShapes + 2; ++i) {
      shapes_->push_back(MakeSpectralTestShape(RandomPose(ShapeCategory::kWorm, 40 + i), 850 + 50 * i, 60 + i, kEig));
    }
  }
  static void TearDownTestSuite() { delete shapes_; }

  static Eigen::MatrixXd Xyz(int s) { return (*shapes_)[s].shape.mesh.V; }

  // CCLB of the network shapes (ground-truth maps, ring + star around the template).
  static CanonicalLatentBasis Cclb(int k1, int k2) {
    const std::vector<SpectralTestShape>& shapes = *shapes_;
    std::vector<MapNetworkShape> views;
    std::vector<Eigen::VectorXd> evals;
    for (int i = 0; i < kNetworkShapes; ++i) {
      views.push_back({&shapes[i].ops.evecs, &shapes[i].ops.mass});
      evals.push_back(shapes[i].ops.evals);
    }
    const PointMapProvider maps = [&](const MapNetworkEdge& e) -> absl::StatusOr<std::vector<int>> {
      absl::StatusOr<GroundTruthMap> gt = GroundTruthCorrespondence(shapes[e.source].shape, shapes[e.target].shape);
      if (!gt.ok()) return gt.status();
      return gt->target_to_source;
    };
    const std::vector<MapNetworkEdge> edges = BuildMapNetworkEdges(std::vector<int>(kNetworkShapes, 0), {0}).value();
    const MapNetwork net = MapNetwork::FromPointMaps(views, edges, k1, maps).value();
    LatentBasisOptions options;
    options.k1 = k1;
    options.k2 = k2;
    return ComputeLatentBasis(net, evals, options).value().cclb;
  }

  // Ytilde of a held-out shape from its ground-truth map template -> shape.
  static Eigen::MatrixXd HeldOutBasis(int s, int k1, const Eigen::MatrixXd& Ytilde_t) {
    const std::vector<SpectralTestShape>& shapes = *shapes_;
    const GroundTruthMap gt = GroundTruthCorrespondence(shapes[0].shape, shapes[s].shape).value();
    const Eigen::MatrixXd C_ts = FunctionalMapFromPointMap(gt.target_to_source, shapes[0].ops.evecs,
                                                           shapes[s].ops.evecs, shapes[s].ops.mass, k1, k1)
                                     .value();
    return ShapeBasisFromTemplate(C_ts, Ytilde_t).value();
  }

  // Shape s's xyz pulled back to the template's vertices.
  static Eigen::MatrixXd PulledBack(int s) {
    const std::vector<SpectralTestShape>& shapes = *shapes_;
    const GroundTruthMap gt = GroundTruthCorrespondence(shapes[s].shape, shapes[0].shape).value();
    const Eigen::MatrixXd X = Xyz(s);
    Eigen::MatrixXd out(gt.target_to_source.size(), 3);
    for (size_t v = 0; v < gt.target_to_source.size(); ++v) out.row(v) = X.row(gt.target_to_source[v]);
    return out;
  }

  static LinearSpectralCodec MakeCodec(const CanonicalLatentBasis& cclb, int k1, int k2, CodecDetail detail) {
    LinearCodecOptions options;
    options.k1 = k1;
    options.k2 = k2;
    options.detail = detail;
    const MeshOperators& t = (*shapes_)[0].ops;
    return LinearSpectralCodec::Create(t.evecs, t.mass, cclb.Ytilde[0], Xyz(0), options).value();
  }

  static std::vector<SpectralTestShape>* shapes_;
};
std::vector<SpectralTestShape>* LinearCodecTest::shapes_ = nullptr;

TEST_F(LinearCodecTest, TemplateRoundTrip) {
  const MeshOperators& t = (*shapes_)[0].ops;
  const Eigen::MatrixXd X = Xyz(0);
  for (auto [k1, k2] : {std::pair{12, 12}, std::pair{12, 8}}) {
    const CanonicalLatentBasis cclb = Cclb(k1, k2);
    const Eigen::MatrixXd& Yt = cclb.Ytilde[0];
    // Detail = template: exact.
    const LinearSpectralCodec with_detail = MakeCodec(cclb, k1, k2, CodecDetail::kTemplate);
    const Eigen::MatrixXd z = with_detail.Encode(t.evecs, t.mass, Yt, X).value();
    EXPECT_LT((z - with_detail.template_code()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((with_detail.Decode(z).value() - X).cwiseAbs().maxCoeff(), 1e-10);
    // Detail none: the M-orthogonal projection onto span(Phi Ytilde); for k2 = k1 the k1-band-limited projection.
    const LinearSpectralCodec plain = MakeCodec(cclb, k1, k2, CodecDetail::kNone);
    const Eigen::MatrixXd decoded = plain.Decode(plain.Encode(t.evecs, t.mass, Yt, X).value()).value();
    const Eigen::MatrixXd Phi = t.evecs.leftCols(k1);
    const Eigen::MatrixXd Q = Eigen::HouseholderQR<Eigen::MatrixXd>(Yt).householderQ() * Eigen::MatrixXd::Identity(k1, k2);
    const Eigen::MatrixXd projection = Phi * (Q * (Q.transpose() * (Phi.transpose() * t.mass.asDiagonal() * X)));
    EXPECT_LT((decoded - projection).cwiseAbs().maxCoeff(), 1e-10) << k1 << " " << k2;
    if (k2 == k1) {
      const Eigen::MatrixXd band = Phi * (Phi.transpose() * t.mass.asDiagonal() * X);
      EXPECT_LT((decoded - band).cwiseAbs().maxCoeff(), 1e-10);
    }
  }
}

TEST_F(LinearCodecTest, HeldOutErrorDecreasesWithBasisSize) {
  std::vector<Eigen::MatrixXd> truths;
  for (int s = kNetworkShapes; s < static_cast<int>(shapes_->size()); ++s) truths.push_back(PulledBack(s));
  double previous[2] = {1e300, 1e300};
  for (auto [k1, k2] : {std::pair{6, 5}, std::pair{12, 10}, std::pair{24, 20}}) {
    const CanonicalLatentBasis cclb = Cclb(k1, k2);
    for (CodecDetail detail : {CodecDetail::kNone, CodecDetail::kTemplate}) {
      const LinearSpectralCodec codec = MakeCodec(cclb, k1, k2, detail);
      double mse = 0;
      for (size_t h = 0; h < truths.size(); ++h) {
        const int s = kNetworkShapes + static_cast<int>(h);
        const MeshOperators& ops = (*shapes_)[s].ops;
        const Eigen::MatrixXd Ys = HeldOutBasis(s, k1, cclb.Ytilde[0]);
        const Eigen::MatrixXd decoded = codec.Decode(codec.Encode(ops.evecs, ops.mass, Ys, Xyz(s)).value()).value();
        mse += (decoded - truths[h]).rowwise().squaredNorm().mean() / truths.size();
      }
      const int d = detail == CodecDetail::kNone ? 0 : 1;
      std::printf("k1 = %2d, k2 = %2d, detail %-8s: held-out MSE per vertex %.6g\n", k1, k2,
                  d == 0 ? "none" : "template", mse);
      EXPECT_LT(mse, previous[d]) << "k1 " << k1 << " k2 " << k2 << " detail " << d;
      previous[d] = mse;
    }
  }
}

TEST_F(LinearCodecTest, GlobalPoolingThroughSpectralPool) {
  const CanonicalLatentBasis cclb = Cclb(1, 1);
  const MeshOperators& ops = (*shapes_)[2].ops;
  Eigen::MatrixXd features(ops.num_vertices(), 4);
  features << Xyz(2), Xyz(2).col(0).array().square() + 1.0;
  const Eigen::MatrixXd z = SpectralPool(ops.evecs, ops.mass, cclb.Ytilde[2], 1, features).value();
  const Eigen::RowVectorXd mean = (ops.mass.transpose() * features) / ops.mass.sum();
  const double sign = z(0, 3) * mean(3) > 0 ? 1 : -1;
  EXPECT_LT((z.row(0) - sign * mean).cwiseAbs().maxCoeff(), 1e-6);
}

// A nearly singular Ytilde (what a bad map makes of C_ts Ytilde_t) must not blow the code up: the direction
// below the cutoff is dropped, the others are solved exactly.
TEST_F(LinearCodecTest, NearlySingularBasisGivesABoundedCode) {
  const MeshOperators& t = (*shapes_)[0].ops;
  const Eigen::MatrixXd X = Xyz(0);
  Eigen::MatrixXd Y = Eigen::MatrixXd::Identity(6, 5);
  const Eigen::MatrixXd exact = SpectralPool(t.evecs, t.mass, Y, 6, X).value();
  Y(4, 4) = 1e-9;  // direction 4 nearly lost
  const Eigen::MatrixXd z = SpectralPool(t.evecs, t.mass, Y, 6, X).value();
  EXPECT_TRUE(z.topRows(4).isApprox(exact.topRows(4), 1e-12));
  EXPECT_LT(z.row(4).norm(), 1e-6);  // the exact pinv would give exact.row(4) / 1e-9
  Y(4, 4) = 0.5;  // above the cutoff: solved exactly
  EXPECT_TRUE(SpectralPool(t.evecs, t.mass, Y, 6, X).value().row(4).isApprox(2.0 * exact.row(4), 1e-12));
}

TEST_F(LinearCodecTest, BadSizes) {
  const MeshOperators& t = (*shapes_)[0].ops;
  const Eigen::MatrixXd Y = Eigen::MatrixXd::Identity(6, 5);
  const Eigen::MatrixXd X = Xyz(0);
  const auto invalid = absl::StatusCode::kInvalidArgument;
  EXPECT_EQ(SpectralPool(t.evecs, t.mass, Y, 7, X).status().code(), invalid);            // Ytilde rows != k1
  EXPECT_EQ(SpectralPool(t.evecs, t.mass, Y, 0, X).status().code(), invalid);            // k1 < 1
  EXPECT_EQ(SpectralPool(t.evecs, t.mass.head(10), Y, 6, X).status().code(), invalid);   // mass length
  EXPECT_EQ(SpectralPool(t.evecs, t.mass, Y, 6, X.topRows(10)).status().code(), invalid);  // feature rows
  EXPECT_EQ(SpectralPool(t.evecs.leftCols(4), t.mass, Y, 6, X).status().code(), invalid);  // basis too narrow
  EXPECT_EQ(SpectralPool(t.evecs, t.mass, Eigen::MatrixXd::Identity(5, 6), 5, X).status().code(), invalid);  // k2 > k1
  EXPECT_EQ(SpectralPool(t.evecs, t.mass, Eigen::MatrixXd::Zero(6, 5), 6, X).status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(SpectralUnpool(t.evecs, Y, 6, Eigen::MatrixXd::Zero(4, 3)).status().code(), invalid);
  EXPECT_TRUE(SpectralPool(t.evecs, t.mass, Y, 6, X).ok());

  LinearCodecOptions options;
  options.k1 = 6;
  options.k2 = 5;
  EXPECT_EQ(LinearSpectralCodec::Create(t.evecs, t.mass, Y, X.leftCols(2), options).status().code(), invalid);
  EXPECT_EQ(LinearSpectralCodec::Create(t.evecs, t.mass, Eigen::MatrixXd::Identity(6, 6), X, options).status().code(),
            invalid);
  options.k2 = 7;
  EXPECT_EQ(LinearSpectralCodec::Create(t.evecs, t.mass, Y, X, options).status().code(), invalid);
  options.k2 = 5;
  const LinearSpectralCodec codec = LinearSpectralCodec::Create(t.evecs, t.mass, Y, X, options).value();
  EXPECT_EQ(codec.Encode(t.evecs, t.mass, Eigen::MatrixXd::Identity(6, 6), X).status().code(), invalid);
  EXPECT_EQ(codec.Encode(t.evecs, t.mass, Y, X.leftCols(2)).status().code(), invalid);
  EXPECT_EQ(codec.Decode(Eigen::MatrixXd::Zero(4, 3)).status().code(), invalid);
  EXPECT_EQ(codec.Decode(Eigen::MatrixXd::Zero(5, 2)).status().code(), invalid);
  EXPECT_EQ(codec.Decode(codec.template_code()).value().rows(), X.rows());
}

}  // namespace
}  // namespace meshae
