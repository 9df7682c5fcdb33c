#include "core/fmap/axiomatic_matching.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "core/common/timer.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/normalization.h"
#include "core/spectral/geodesics.h"
#include "fmap_test_shapes.h"

namespace meshae {
namespace {

// Mean rest-pose distance between the source point each target vertex is mapped to and the target vertex,
// relative to sqrt(rest area of the source): corresponding points coincide on the rest pose.
double RestError(const SyntheticShape& source, const SyntheticShape& target, const std::vector<int>& t2s) {
  double sum = 0;
  for (size_t v = 0; v < t2s.size(); ++v) {
    sum += (source.canonical_rest.row(t2s[v]) - target.canonical_rest.row(v)).norm();
  }
  return sum / t2s.size() / std::sqrt(SurfaceArea(TriMesh{source.canonical_rest, source.mesh.F}));
}

MeshOperators Operators(const TriMesh& mesh, int k) {
  MeshOperatorOptions options;
  options.k_eig = k;
  options.compute_gradients = false;
  return ComputeMeshOperators(mesh, options).value();
}

AxiomaticMatchOptions SmallOptions() {
  AxiomaticMatchOptions options;
  options.k_descriptor_fit = 20;
  options.zoomout.k_end = 50;
  options.zoomout.step = 5;
  return options;
}

// Another tessellation of `pose`, rotated and translated, then area-normalised.
SyntheticShape MovedRemesh(const ShapePose& pose, int vertices, uint64_t seed, double angle) {
  SyntheticShape moved = GenerateSyntheticShape(pose, vertices, seed).value();
  const Eigen::Matrix3d R = Eigen::AngleAxisd(angle, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  moved.mesh.V = ((moved.mesh.V * R.transpose()).rowwise() + Eigen::RowVector3d(3, -1, 2)).eval();
  EXPECT_TRUE(NormalizeArea(moved.mesh).ok());
  return moved;
}

TEST(MatchAxiomaticTest, MatchesTwoTessellationsOfOnePose) {
  const ShapePose pose = RandomPose(ShapeCategory::kQuadruped, 5);
  const SpectralTestShape s = MakeSpectralTestShape(pose, 1500, 1, 50);
  const SyntheticShape t = MovedRemesh(pose, 1700, 2, 0.7);
  const MeshOperators t_ops = Operators(t.mesh, 50);
  for (double weight : {0.0, kRecommendedOrientationWeight}) {
    AxiomaticMatchOptions options = SmallOptions();
    options.orientation_weight = weight;
    const AxiomaticMatch m = MatchAxiomatic(s.shape.mesh, s.ops, t.mesh, t_ops, options).value();
    ASSERT_EQ(m.target_to_source.size(), static_cast<size_t>(t.mesh.num_vertices()));
    EXPECT_EQ(m.C_source_to_target.rows(), 50);
    EXPECT_EQ(m.C_initial_source_to_target.rows(), 20);
    const double error = RestError(s.shape, t, m.target_to_source);
    std::printf("orientation weight %g: error %.4f sqrt(area), fmap %.3f s, zoomout %.3f s\n", weight, error,
                m.seconds.fmap, m.seconds.zoomout);
    EXPECT_LT(error, 0.05);
    EXPECT_GE(m.seconds.fmap, 0);
    options.zoomout_samples = 300;
    const AxiomaticMatch fast = MatchAxiomatic(s.shape.mesh, s.ops, t.mesh, t_ops, options).value();
    EXPECT_LT(RestError(s.shape, t, fast.target_to_source), 0.06);
  }
}

// The quadruped's rest pose is left-right symmetric, so against a moved remesh of itself WKS alone cannot tell
// the map from its mirror image: which one plain matching finds is up to tessellation noise. The orientation term
// must find the right one every time. (The worm and the star have orientation-preserving symmetries too,
// rotations about the body axis and by 72 degrees, which no orientation term can resolve, so they are left out.)
TEST(MatchAxiomaticTest, OrientationTermResolvesTheMirrorAmbiguity) {
  int plain_flips = 0, oriented_flips = 0, cases = 0;
  for (ShapeCategory category : {ShapeCategory::kQuadruped}) {
    const ShapePose pose = RestPose(category);
    for (uint64_t seed = 1; seed <= 8; ++seed) {
      const SpectralTestShape s = MakeSpectralTestShape(pose, 1200, 10 * seed, 50);
      const SyntheticShape t = MovedRemesh(pose, 1400, 10 * seed + 1, 0.3 * seed);
      const MeshOperators t_ops = Operators(t.mesh, 50);
      AxiomaticMatchOptions options = SmallOptions();
      const double plain = RestError(s.shape, t, MatchAxiomatic(s.shape.mesh, s.ops, t.mesh, t_ops, options)
                                                     .value().target_to_source);
      options.orientation_weight = kRecommendedOrientationWeight;
      const double oriented = RestError(s.shape, t, MatchAxiomatic(s.shape.mesh, s.ops, t.mesh, t_ops, options)
                                                        .value().target_to_source);
      std::printf("%d seed %d: plain %.4f, oriented %.4f\n", static_cast<int>(category), static_cast<int>(seed),
                  plain, oriented);
      ++cases;
      plain_flips += plain > 0.1;
      oriented_flips += oriented > 0.1;
    }
  }
  std::printf("flipped (error > 0.1 sqrt(area)): plain %d / %d, oriented %d / %d\n", plain_flips, cases,
              oriented_flips, cases);
  EXPECT_EQ(oriented_flips, 0);
}

// Several orientation weights: each candidate is scored, the best one is refined, and the recommended options
// (which try several) still resolve the mirror ambiguity.
TEST(MatchAxiomaticTest, CandidateWeightsAreScoredAndTheBestIsKept) {
  const ShapePose pose = RestPose(ShapeCategory::kQuadruped);
  const SpectralTestShape s = MakeSpectralTestShape(pose, 1200, 31, 50);
  const SyntheticShape t = MovedRemesh(pose, 1400, 32, 0.4);
  MeshOperatorOptions op_options;
  op_options.k_eig = 50;
  const MeshOperators t_ops = ComputeMeshOperators(t.mesh, op_options).value();
  AxiomaticMatchOptions options = SmallOptions();
  options.orientation_weight = kRecommendedOrientationWeight;
  options.extra_orientation_weights = {0.5, 2.0, 0.5};  // the repeat is tried once
  options.zoomout_samples = 300;
  const AxiomaticMatch m = MatchAxiomatic(s.shape.mesh, s.ops, t.mesh, t_ops, options).value();
  ASSERT_EQ(m.candidate_scores.size(), 3u);
  const std::vector<double> weights = {kRecommendedOrientationWeight, 0.5, 2.0};
  const size_t best = std::min_element(m.candidate_scores.begin(), m.candidate_scores.end()) -
                      m.candidate_scores.begin();
  EXPECT_EQ(m.chosen_orientation_weight, weights[best]);
  EXPECT_LT(RestError(s.shape, t, m.target_to_source), 0.06);
  // A correct map preserves descriptors and orientation far better than its mirror image would (~2).
  EXPECT_LT(m.quality.orientation_residual, 0.5);
  EXPECT_LT(m.quality.descriptor_residual, 0.5);
  EXPECT_GE(m.quality.orthogonality_error, 0);

  options.extra_orientation_weights = {-1.0};
  EXPECT_EQ(MatchAxiomatic(s.shape.mesh, s.ops, t.mesh, t_ops, options).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// A shape matched to itself: the identity map, and a quality score of zero residuals.
TEST(MatchAxiomaticTest, SelfMatchHasPerfectQuality) {
  const SpectralTestShape s = MakeSpectralTestShape(RandomPose(ShapeCategory::kStar, 2), 900, 5, 50);
  AxiomaticMatchOptions options = SmallOptions();
  options.orientation_weight = kRecommendedOrientationWeight;
  const AxiomaticMatch m = MatchAxiomatic(s.shape.mesh, s.ops, s.shape.mesh, s.ops, options).value();
  int fixed = 0;
  for (size_t v = 0; v < m.target_to_source.size(); ++v) fixed += m.target_to_source[v] == static_cast<int>(v);
  EXPECT_EQ(fixed, static_cast<int>(m.target_to_source.size()));
  EXPECT_LT(m.quality.descriptor_residual, 1e-10);
  EXPECT_LT(m.quality.orientation_residual, 1e-10);
  EXPECT_LT(m.quality.orthogonality_error, 1e-10);
}

// A side prepared once (what the server keeps per template) gives exactly the result of matching from scratch.
TEST(MatchAxiomaticTest, PreparedSourceSideGivesTheSameMatch) {
  const ShapePose pose = RandomPose(ShapeCategory::kQuadruped, 4);
  const SpectralTestShape s = MakeSpectralTestShape(pose, 1100, 41, 50);
  const SyntheticShape t = MovedRemesh(pose, 1300, 42, 0.5);
  MeshOperatorOptions op_options;
  op_options.k_eig = 50;
  const MeshOperators t_ops = ComputeMeshOperators(t.mesh, op_options).value();
  AxiomaticMatchOptions options = SmallOptions();
  options.orientation_weight = kRecommendedOrientationWeight;
  options.extra_orientation_weights = {0.5};
  options.zoomout_samples = 300;
  const AxiomaticMatch direct = MatchAxiomatic(s.shape.mesh, s.ops, t.mesh, t_ops, options).value();
  const MatchSide side = PrepareMatchSide(s.shape.mesh, s.ops, options).value();
  const AxiomaticMatch prepared = MatchAxiomatic(side, s.ops, t.mesh, t_ops, options).value();
  EXPECT_EQ(prepared.target_to_source, direct.target_to_source);
  EXPECT_EQ(prepared.candidate_scores, direct.candidate_scores);
  EXPECT_TRUE(prepared.C_source_to_target.isApprox(direct.C_source_to_target, 0));
  // A side prepared under other options, or used with another shape's operators, is refused.
  AxiomaticMatchOptions other = options;
  other.zoomout_samples = 200;
  EXPECT_EQ(MatchAxiomatic(side, s.ops, t.mesh, t_ops, other).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(MatchAxiomatic(side, t_ops, t.mesh, t_ops, options).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(MatchAxiomaticTest, BadInputsAreInvalidArgument) {
  const ShapePose pose = RandomPose(ShapeCategory::kWorm, 1);
  const SpectralTestShape s = MakeSpectralTestShape(pose, 600, 1, 50);
  const SpectralTestShape t = MakeSpectralTestShape(pose, 650, 2, 50);
  const AxiomaticMatchOptions good = SmallOptions();
  ASSERT_TRUE(MatchAxiomatic(s.shape.mesh, s.ops, t.shape.mesh, t.ops, good).ok());
  auto code = [&](const AxiomaticMatchOptions& o) {
    return MatchAxiomatic(s.shape.mesh, s.ops, t.shape.mesh, t.ops, o).status().code();
  };
  const auto kInvalid = absl::StatusCode::kInvalidArgument;
  AxiomaticMatchOptions o = good;
  o.orientation_weight = -1;
  EXPECT_EQ(code(o), kInvalid);
  o = good;
  o.orientation_weight = std::nan("");
  EXPECT_EQ(code(o), kInvalid);
  o = good;
  o.zoomout.k_end = 60;  // more than the 50 eigenpairs
  EXPECT_EQ(code(o), kInvalid);
  o = good;
  o.k_descriptor_fit = 0;
  EXPECT_EQ(code(o), kInvalid);
  o = good;
  o.zoomout_samples = -1;
  EXPECT_EQ(code(o), kInvalid);
  o = good;
  o.zoomout_samples = 10000;  // more samples than vertices: every vertex is a sample
  EXPECT_EQ(code(o), absl::StatusCode::kOk);
  o = good;
  o.orientation_weight = 1;
  o.orientation_descriptors = 0;
  EXPECT_EQ(code(o), kInvalid);
  // Operators of another mesh.
  EXPECT_EQ(MatchAxiomatic(s.shape.mesh, t.ops, t.shape.mesh, t.ops, good).status().code(), kInvalid);
  EXPECT_EQ(MatchAxiomatic(TriMesh{}, s.ops, t.shape.mesh, t.ops, good).status().code(), kInvalid);
}

// FAUST_r, the first N test pairs (MESHAE_FAUST_PAIRS, default 20), plain vs orientation-aware WKS matching with
// sampled ZoomOut 30 -> 120 (500 samples per shape). Geodesic (Dijkstra) error on the source mesh x100 /
// sqrt(source area), per pair and mean / median. Weights from MESHAE_ORIENT_WEIGHTS ("0,0.05" by default).
// Results: docs/benchmarks.md, "Matching".
TEST(MatchAxiomaticBenchmark, DISABLED_FaustOrientation) {
  const std::string root = "../shared/data/faust_r/";
  std::ifstream pairs_file(root + "test_pairs.txt");
  if (!pairs_file) GTEST_SKIP() << "no FAUST_r at " << root;
  const int num_pairs = std::getenv("MESHAE_FAUST_PAIRS") ? std::atoi(std::getenv("MESHAE_FAUST_PAIRS")) : 20;
  std::vector<double> weights;
  {
    std::stringstream list(std::getenv("MESHAE_ORIENT_WEIGHTS") ? std::getenv("MESHAE_ORIENT_WEIGHTS") : "0,0.05");
    std::string item;
    while (std::getline(list, item, ',')) weights.push_back(std::atof(item.c_str()));
  }
  struct Shape {
    TriMesh mesh;
    MeshOperators ops;
    std::vector<int> vts;
  };
  std::map<std::string, Shape> shapes;
  auto load = [&](const std::string& name) -> const Shape& {
    auto it = shapes.find(name);
    if (it != shapes.end()) return it->second;
    Shape s;
    s.mesh = ReadMesh(root + "shapes/" + name + ".off").value();
    EXPECT_TRUE(NormalizeArea(s.mesh).ok());
    s.ops = Operators(s.mesh, 128);
    s.vts = ReadVtsFile(root + "corres/" + name + ".vts").value();  // 0-based on return
    return shapes.emplace(name, std::move(s)).first->second;
  };
  std::vector<std::vector<double>> errors(weights.size());
  std::vector<double> seconds(weights.size(), 0);
  std::string a, b;
  // MESHAE_FAUST_SKIP: start after that many pairs (a held-out check of a weight chosen on the first ones).
  const int skip = std::getenv("MESHAE_FAUST_SKIP") ? std::atoi(std::getenv("MESHAE_FAUST_SKIP")) : 0;
  for (int p = 0; p < skip && (pairs_file >> a >> b); ++p) {
  }
  for (int p = 0; p < num_pairs && (pairs_file >> a >> b); ++p) {
    const Shape& src = load(a);
    const Shape& tgt = load(b);
    std::printf("%s -> %s:", a.c_str(), b.c_str());
    for (size_t w = 0; w < weights.size(); ++w) {
      AxiomaticMatchOptions options;
      options.zoomout_samples = 500;
      options.orientation_weight = weights[w];
      const AxiomaticMatch m = MatchAxiomatic(src.mesh, src.ops, tgt.mesh, tgt.ops, options).value();
      seconds[w] += m.seconds.fmap + m.seconds.zoomout;
      std::vector<int> predicted, truth;
      for (size_t k = 0; k < tgt.vts.size() && k < src.vts.size(); ++k) {
        predicted.push_back(m.target_to_source[tgt.vts[k]]);
        truth.push_back(src.vts[k]);
      }
      GeodesicErrorOptions geo;
      geo.method = GeodesicMethod::kDijkstra;
      const GeodesicError e = ComputeGeodesicError(src.mesh, predicted, truth, geo).value();
      errors[w].push_back(e.mean);
      std::printf("  w=%g %.2f (fit %.3f s)", weights[w], e.mean, m.seconds.fmap);
    }
    std::printf("\n");
    std::fflush(stdout);
  }
  for (size_t w = 0; w < weights.size(); ++w) {
    std::vector<double> e = errors[w];
    if (e.empty()) continue;
    std::sort(e.begin(), e.end());
    double mean = 0;
    int above = 0;
    for (double x : e) {
      mean += x / e.size();
      above += x > 10;
    }
    const double median = e.size() % 2 ? e[e.size() / 2] : 0.5 * (e[e.size() / 2 - 1] + e[e.size() / 2]);
    std::printf("weight %g: mean %.2f median %.2f, %d of %zu pairs above 10 (flips), %.3f s per pair\n", weights[w],
                mean, median, above, e.size(), seconds[w] / e.size());
  }
}

}  // namespace
}  // namespace meshae
