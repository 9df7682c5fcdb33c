#include "core/fmap/zoomout.h"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "core/fmap/functional_map.h"
#include "core/fmap/map_conversion.h"
#include "core/fmap/sampling.h"
#include "core/spectral/descriptors.h"
#include "fmap_test_shapes.h"

namespace meshae {
namespace {

// Errors are measured on the category's rest pose (canonical_rest), where corresponding points coincide.
double RestArea(const SyntheticShape& s) { return SurfaceArea(TriMesh{s.canonical_rest, s.mesh.F}); }

double MeanRestEdgeLength(const SyntheticShape& s) {
  double sum = 0;
  for (Eigen::Index f = 0; f < s.mesh.F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      sum += (s.canonical_rest.row(s.mesh.F(f, c)) - s.canonical_rest.row(s.mesh.F(f, (c + 1) % 3))).norm();
    }
  }
  return sum / (3.0 * s.mesh.F.rows());
}

// Mean rest-pose distance between the source point a target vertex maps to and the target vertex itself,
// relative to sqrt(rest area of the source).
double MeanRelativeError(const SyntheticShape& source, const SyntheticShape& target,
                         const std::vector<int>& target_to_source) {
  double sum = 0;
  for (size_t v = 0; v < target_to_source.size(); ++v) {
    sum += (source.canonical_rest.row(target_to_source[v]) - target.canonical_rest.row(v)).norm();
  }
  return sum / target_to_source.size() / std::sqrt(RestArea(source));
}

ZoomOutOptions SmallZoomOut() {
  ZoomOutOptions options;
  options.k_start = 20;
  options.k_end = 60;
  options.step = 4;
  return options;
}

TEST(ZoomOutTest, KeepsAGroundTruthMapNearlyFixed) {
  const ShapePose pose = RandomPose(ShapeCategory::kQuadruped, 5);
  const SpectralTestShape s = MakeSpectralTestShape(pose, 1500, 1, 64);
  const SpectralTestShape t = MakeSpectralTestShape(pose, 1800, 2, 64);
  const std::vector<int> truth = GroundTruthCorrespondence(s.shape, t.shape).value().target_to_source;
  const ZoomOutResult r = ZoomOutFromPointMap(truth, s.ops.evecs, t.ops.evecs, t.ops.mass, SmallZoomOut()).value();
  EXPECT_EQ(r.iterations, 10);
  ASSERT_EQ(r.target_to_source.size(), truth.size());
  ASSERT_EQ(r.C_source_to_target.rows(), 60);
  const double edge = MeanRestEdgeLength(s.shape);
  int within = 0;
  for (size_t v = 0; v < truth.size(); ++v) {
    const double d = (s.shape.canonical_rest.row(r.target_to_source[v]) - s.shape.canonical_rest.row(truth[v])).norm();
    if (d <= edge) ++within;
  }
  const double fraction = double(within) / truth.size();
  std::printf("ZoomOut from ground truth: %.4f of target vertices within one edge length of the truth; mean error "
              "%.4f sqrt(area) (truth itself %.4f)\n",
              fraction, MeanRelativeError(s.shape, t.shape, r.target_to_source),
              MeanRelativeError(s.shape, t.shape, truth));
  EXPECT_GT(fraction, 0.9);

  // Accelerated on farthest point samples.
  ZoomOutSamples samples;
  samples.source = FarthestPointSampling(s.shape.mesh.V, 500).value();
  samples.target = FarthestPointSampling(t.shape.mesh.V, 500).value();
  const ZoomOutResult fast =
      ZoomOutFromPointMap(truth, s.ops.evecs, t.ops.evecs, t.ops.mass, SmallZoomOut(), samples).value();
  const double fast_error = MeanRelativeError(s.shape, t.shape, fast.target_to_source);
  std::printf("ZoomOut from ground truth on 500 + 500 samples: mean error %.4f sqrt(area)\n", fast_error);
  EXPECT_LT(fast_error, 0.015);
}

TEST(ZoomOutTest, MatchesARigidlyMovedRemeshedShapeFromWks) {
  const ShapePose pose = RandomPose(ShapeCategory::kQuadruped, 5);
  const SpectralTestShape s = MakeSpectralTestShape(pose, 1500, 1, 64);
  // The target: the same pose, an independent tessellation, rotated and translated before normalisation.
  SyntheticShape moved = GenerateSyntheticShape(pose, 1800, 2).value();
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  moved.mesh.V = ((moved.mesh.V * R.transpose()).rowwise() + Eigen::RowVector3d(3, -1, 2)).eval();
  ASSERT_TRUE(NormalizeArea(moved.mesh).ok());
  MeshOperatorOptions op_options;
  op_options.k_eig = 64;
  op_options.compute_gradients = false;
  const MeshOperators t = ComputeMeshOperators(moved.mesh, op_options).value();

  const Eigen::MatrixXd ds = WaveKernelSignature(s.ops.evals, s.ops.evecs, s.ops.mass).value();
  const Eigen::MatrixXd dt = WaveKernelSignature(t.evals, t.evecs, t.mass).value();
  FunctionalMapSolveOptions solve;
  solve.mu = 1e-3;
  solve.mask = LaplacianMaskKind::kPlain;
  const ZoomOutOptions options = SmallZoomOut();
  const Eigen::MatrixXd C0 =
      FunctionalMapFromDescriptors(s.ops, ds, t, dt, options.k_start, options.k_start, solve).value();
  const std::vector<int> initial = PointMapFromFunctionalMap(C0, s.ops.evecs, t.evecs).value();
  const ZoomOutResult r = ZoomOut(C0, s.ops.evecs, t.evecs, t.mass, options).value();
  const double before = MeanRelativeError(s.shape, moved, initial);
  const double after = MeanRelativeError(s.shape, moved, r.target_to_source);
  std::printf("WKS fmap -> ZoomOut: mean error %.4f sqrt(area) before ZoomOut, %.4f after\n", before, after);
  EXPECT_LT(after, 0.05);
  EXPECT_LE(after, before);

  ZoomOutSamples samples;
  samples.source = FarthestPointSampling(s.shape.mesh.V, 500).value();
  samples.target = FarthestPointSampling(moved.mesh.V, 500).value();
  const ZoomOutResult fast = ZoomOut(C0, s.ops.evecs, t.evecs, t.mass, options, samples).value();
  const double fast_error = MeanRelativeError(s.shape, moved, fast.target_to_source);
  std::printf("  on 500 + 500 samples: %.4f\n", fast_error);
  EXPECT_LT(fast_error, 0.05);
}

TEST(ZoomOutTest, EveryVertexWithMassWeightsIsExactZoomOut) {
  // The sampled fit with all vertices and M as weights is the M-weighted least squares, i.e. Phi_t^T M Phi_s[T].
  const ShapePose pose = RandomPose(ShapeCategory::kQuadruped, 5);
  const SpectralTestShape s = MakeSpectralTestShape(pose, 700, 1, 40);
  const SpectralTestShape t = MakeSpectralTestShape(pose, 800, 2, 40);
  const std::vector<int> truth = GroundTruthCorrespondence(s.shape, t.shape).value().target_to_source;
  ZoomOutOptions options;
  options.k_start = 10;
  options.k_end = 40;
  options.step = 5;
  ZoomOutSamples all;
  for (int u = 0; u < s.ops.num_vertices(); ++u) all.source.push_back(u);
  for (int v = 0; v < t.ops.num_vertices(); ++v) all.target.push_back(v);
  all.target_weights = t.ops.mass;
  const ZoomOutResult exact = ZoomOutFromPointMap(truth, s.ops.evecs, t.ops.evecs, t.ops.mass, options).value();
  const ZoomOutResult sampled =
      ZoomOutFromPointMap(truth, s.ops.evecs, t.ops.evecs, t.ops.mass, options, all).value();
  EXPECT_EQ(sampled.iterations, exact.iterations);
  EXPECT_LT((sampled.C_source_to_target - exact.C_source_to_target).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_EQ(sampled.target_to_source, exact.target_to_source);
}

TEST(ZoomOutTest, BadSizesAreInvalidArgument) {
  const SpectralTestShape s = MakeSpectralTestShape(RandomPose(ShapeCategory::kWorm, 1), 600, 1, 30);
  const Eigen::MatrixXd& phi = s.ops.evecs;
  ZoomOutOptions options;
  options.k_start = 10;
  options.k_end = 30;
  options.step = 5;
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(10, 10);
  ASSERT_TRUE(ZoomOut(I, phi, phi, s.ops.mass, options).ok());
  const auto kInvalid = absl::StatusCode::kInvalidArgument;
  EXPECT_EQ(ZoomOut(Eigen::MatrixXd::Identity(11, 10), phi, phi, s.ops.mass, options).status().code(), kInvalid);
  EXPECT_EQ(ZoomOut(I, phi, phi, s.ops.mass.head(10), options).status().code(), kInvalid);
  ZoomOutOptions too_big = options;
  too_big.k_end = 31;
  EXPECT_EQ(ZoomOut(I, phi, phi, s.ops.mass, too_big).status().code(), kInvalid);
  ZoomOutOptions no_step = options;
  no_step.step = 0;
  EXPECT_EQ(ZoomOut(I, phi, phi, s.ops.mass, no_step).status().code(), kInvalid);
  EXPECT_EQ(ZoomOutFromPointMap(std::vector<int>(5, 0), phi, phi, s.ops.mass, options).status().code(), kInvalid);
  ZoomOutSamples few;  // fewer target samples than k_end
  few.source = {0, 1, 2};
  few.target = {0, 1, 2};
  EXPECT_EQ(ZoomOut(I, phi, phi, s.ops.mass, options, few).status().code(), kInvalid);
  ZoomOutSamples outside;
  outside.source = {0, 1, static_cast<int>(phi.rows())};
  outside.target = FarthestPointSampling(s.shape.mesh.V, 40).value();
  EXPECT_EQ(ZoomOut(I, phi, phi, s.ops.mass, options, outside).status().code(), kInvalid);
  outside.source = {0, 1, 2};
  EXPECT_TRUE(ZoomOut(I, phi, phi, s.ops.mass, options, outside).ok());
  outside.target_weights = Eigen::VectorXd::Ones(39);
  EXPECT_EQ(ZoomOut(I, phi, phi, s.ops.mass, options, outside).status().code(), kInvalid);
  outside.target_weights = Eigen::VectorXd::Zero(40);
  EXPECT_EQ(ZoomOut(I, phi, phi, s.ops.mass, options, outside).status().code(), kInvalid);
}

}  // namespace
}  // namespace meshae
