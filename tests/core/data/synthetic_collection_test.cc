#include "core/data/synthetic_collection.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "core/common/file_util.h"
#include "core/common/timer.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/primitives.h"
#include "core/mesh/validation.h"

namespace meshae {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;

// ----------------------------------------------------------------------------------------------------------------
// Helpers.

int64_t CountEdges(const FaceMatrix& F) {
  std::set<std::pair<int, int>> edges;
  for (int64_t f = 0; f < F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int a = F(f, c), b = F(f, (c + 1) % 3);
      edges.insert({std::min(a, b), std::max(a, b)});
    }
  }
  return static_cast<int64_t>(edges.size());
}

double MeanEdgeLength(const TriMesh& mesh) {
  double sum = 0.0;
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    for (int c = 0; c < 3; ++c) sum += (mesh.V.row(mesh.F(f, c)) - mesh.V.row(mesh.F(f, (c + 1) % 3))).norm();
  }
  return sum / (3.0 * mesh.num_faces());
}

double BoundingBoxDiagonal(const TriMesh& mesh) {
  return (mesh.V.colwise().maxCoeff() - mesh.V.colwise().minCoeff()).norm();
}

// Distance from every row of `from` to the nearest row of `to` (brute force: a few thousand points).
std::vector<double> NearestDistances(const VertexMatrix& from, const VertexMatrix& to) {
  std::vector<double> out(from.rows());
  for (int64_t i = 0; i < from.rows(); ++i) out[i] = (to.rowwise() - from.row(i)).rowwise().norm().minCoeff();
  return out;
}

bool SegmentCrossesTriangle(const Vector3d& p, const Vector3d& q, const Vector3d& a, const Vector3d& b,
                            const Vector3d& c) {
  const Vector3d d = q - p, e1 = b - a, e2 = c - a;
  const Vector3d h = d.cross(e2);
  const double det = e1.dot(h);
  if (std::abs(det) < 1e-14) return false;  // parallel: coplanar overlaps are not what this test looks for
  const double inv = 1.0 / det;
  const Vector3d s = p - a;
  const double u = inv * s.dot(h);
  if (u < 0 || u > 1) return false;
  const Vector3d k = s.cross(e1);
  const double v = inv * d.dot(k);
  if (v < 0 || u + v > 1) return false;
  const double t = inv * e2.dot(k);
  return t > 0 && t < 1;
}

// Number of pairs of faces without a common vertex that cross each other. A uniform grid (cells of two mean edge
// lengths) limits the candidate pairs; a pair is tested only in the cell holding the lowest corner of the overlap
// of the two bounding boxes, so each pair is tested once.
int CountSelfIntersections(const TriMesh& mesh) {
  const double cell = 2.0 * MeanEdgeLength(mesh);
  const int64_t nf = mesh.num_faces();
  std::vector<Eigen::Array3d> lo(nf), hi(nf);
  auto cell_of = [&](const Eigen::Array3d& x) { return (x / cell).floor().cast<int64_t>().eval(); };
  auto key = [](int64_t x, int64_t y, int64_t z) {
    return (static_cast<uint64_t>(x + (1 << 20)) << 42) | (static_cast<uint64_t>(y + (1 << 20)) << 21) |
           static_cast<uint64_t>(z + (1 << 20));
  };
  std::unordered_map<uint64_t, std::vector<int>> grid;
  for (int64_t f = 0; f < nf; ++f) {
    lo[f] = hi[f] = mesh.V.row(mesh.F(f, 0)).transpose().array();
    for (int c = 1; c < 3; ++c) {
      lo[f] = lo[f].min(mesh.V.row(mesh.F(f, c)).transpose().array());
      hi[f] = hi[f].max(mesh.V.row(mesh.F(f, c)).transpose().array());
    }
    const Eigen::Array<int64_t, 3, 1> a = cell_of(lo[f]), b = cell_of(hi[f]);
    for (int64_t x = a.x(); x <= b.x(); ++x)
      for (int64_t y = a.y(); y <= b.y(); ++y)
        for (int64_t z = a.z(); z <= b.z(); ++z) grid[key(x, y, z)].push_back(static_cast<int>(f));
  }
  auto vertex = [&](int64_t f, int c) { return Vector3d(mesh.V.row(mesh.F(f, c)).transpose()); };
  int crossings = 0;
  for (const auto& [cell_key, faces] : grid) {
    for (size_t i = 0; i < faces.size(); ++i) {
      for (size_t j = i + 1; j < faces.size(); ++j) {
        const int f = faces[i], g = faces[j];
        const Eigen::Array3d overlap_lo = lo[f].max(lo[g]), overlap_hi = hi[f].min(hi[g]);
        if ((overlap_lo > overlap_hi).any()) continue;
        const Eigen::Array<int64_t, 3, 1> home = cell_of(overlap_lo);
        if (key(home.x(), home.y(), home.z()) != cell_key) continue;
        bool shared = false;
        for (int a = 0; a < 3; ++a)
          for (int b = 0; b < 3; ++b) shared |= mesh.F(f, a) == mesh.F(g, b);
        if (shared) continue;
        bool crosses = false;
        for (int c = 0; c < 3 && !crosses; ++c) {
          crosses = SegmentCrossesTriangle(vertex(f, c), vertex(f, (c + 1) % 3), vertex(g, 0), vertex(g, 1),
                                           vertex(g, 2)) ||
                    SegmentCrossesTriangle(vertex(g, c), vertex(g, (c + 1) % 3), vertex(f, 0), vertex(f, 1),
                                           vertex(f, 2));
        }
        crossings += crosses;
      }
    }
  }
  return crossings;
}

std::map<std::string, std::string> ReadTree(const fs::path& root) {
  std::map<std::string, std::string> files;
  for (const auto& entry : fs::recursive_directory_iterator(root)) {
    if (!entry.is_regular_file()) continue;
    absl::StatusOr<std::string> bytes = ReadFileToString(entry.path().string());
    EXPECT_TRUE(bytes.ok()) << bytes.status();
    files[fs::relative(entry.path(), root).string()] = bytes.ok() ? *bytes : "";
  }
  return files;
}

// "ux uy uz rx ry rz" lines.
std::vector<std::array<double, 6>> ReadCanonicalFile(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::array<double, 6>> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream fields(line);
    std::array<double, 6> row;
    for (double& x : row) fields >> x;
    EXPECT_TRUE(static_cast<bool>(fields)) << path << ": " << line;
    rows.push_back(row);
  }
  return rows;
}

fs::path FreshTempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / absl::StrCat("meshae_synthetic_test_", name, "_", getpid());
  fs::remove_all(dir);
  return dir;
}

// A small collection for the tests that generate more than once.
SyntheticCollectionOptions SmallOptions(uint64_t seed) {
  SyntheticCollectionOptions options;
  options.seed = seed;
  options.shapes_per_category = 3;
  options.min_vertices = 600;
  options.max_vertices = 900;
  options.num_landmarks = 200;
  return options;
}

TEST(SelfIntersectionCheckTest, FindsOverlapsAndAcceptsASphere) {
  // The check below is only worth something if it can fail.
  const TriMesh sphere = MakeIcosphere(3);
  EXPECT_EQ(CountSelfIntersections(sphere), 0);
  TriMesh shifted = MakeIcosphere(3);
  shifted.V.col(0).array() += 1.0;
  EXPECT_GT(CountSelfIntersections(ConcatenateMeshes(sphere, shifted)), 0);
}

// ----------------------------------------------------------------------------------------------------------------
// The default collection, generated once for the whole suite.

class DefaultCollectionTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    Stopwatch watch;
    absl::StatusOr<SyntheticCollection> generated = GenerateSyntheticCollection();
    generation_seconds_ = watch.Seconds();
    ASSERT_TRUE(generated.ok()) << generated.status();
    collection_ = new SyntheticCollection(*std::move(generated));
    std::printf("default collection: %zu shapes generated in %.2f s\n", collection_->shapes.size(),
                generation_seconds_);
  }
  static void TearDownTestSuite() {
    delete collection_;
    collection_ = nullptr;
  }
  void SetUp() override { ASSERT_NE(collection_, nullptr); }

  static const SyntheticCollection& collection() { return *collection_; }
  static SyntheticCollection* collection_;
  static double generation_seconds_;
};
SyntheticCollection* DefaultCollectionTest::collection_ = nullptr;
double DefaultCollectionTest::generation_seconds_ = 0.0;

// The default collection is generated once per process, and ctest runs every test in a process of its own, so
// its checks are grouped into a few tests.

TEST_F(DefaultCollectionTest, ContentsMatchTheSpecification) {
  const SyntheticCollection& c = collection();
  EXPECT_GE(c.shapes.size(), 40u);
  EXPECT_GE(c.categories.size(), 2u);
  std::map<ShapeCategory, int> per_category;
  std::set<std::string> names;
  for (const SyntheticShape& shape : c.shapes) {
    ++per_category[shape.category()];
    EXPECT_TRUE(names.insert(shape.name).second) << "duplicate name " << shape.name;
    EXPECT_THAT(shape.name, ::testing::StartsWith(absl::StrCat(ShapeCategoryName(shape.category()), "_")));
  }
  EXPECT_EQ(per_category.size(), c.categories.size());
  for (const SyntheticCategory& category : c.categories) {
    const SyntheticShape& templ = c.shapes[category.template_index];
    EXPECT_TRUE(templ.is_template);
    EXPECT_EQ(templ.category(), category.category);
    EXPECT_EQ(templ.name, absl::StrCat(ShapeCategoryName(category.category), "_000"));
    EXPECT_EQ(templ.pose.parameters, RestPose(category.category).parameters);
    EXPECT_EQ(category.landmarks.sphere.rows(), c.options.num_landmarks);
  }

  // Vertex counts.
  std::set<int64_t> counts;
  for (const SyntheticShape& shape : c.shapes) {
    EXPECT_GE(shape.mesh.num_vertices(), 1000) << shape.name;
    EXPECT_LE(shape.mesh.num_vertices(), 4000) << shape.name;
    EXPECT_EQ(shape.canonical.rows(), shape.mesh.num_vertices());
    EXPECT_EQ(shape.canonical_rest.rows(), shape.mesh.num_vertices());
    counts.insert(shape.mesh.num_vertices());
  }
  // Counts are drawn independently from 3001 values, so a few may collide.
  EXPECT_GE(counts.size(), c.shapes.size() * 9 / 10);

  // Connectivity differs between shapes of one category.
  for (const SyntheticCategory& category : c.categories) {
    const SyntheticShape& a = c.shapes[category.template_index + 1];
    const SyntheticShape& b = c.shapes[category.template_index + 2];
    ASSERT_EQ(a.category(), b.category());
    const bool same_faces = a.mesh.F.rows() == b.mesh.F.rows() && a.mesh.F == b.mesh.F;
    EXPECT_FALSE(same_faces) << a.name << " and " << b.name;
  }
}

TEST_F(DefaultCollectionTest, MeshesAreValidWellShapedAndFreeOfSelfIntersections) {
  for (const SyntheticShape& shape : collection().shapes) {
    MeshReport report;
    EXPECT_TRUE(ValidateMesh(shape.mesh, ValidationPolicy::Strict(), &report).ok())
        << shape.name << "\n" << FormatReport(report);
    EXPECT_EQ(report.num_components, 1) << shape.name;
    EXPECT_EQ(report.num_boundary_edges, 0) << shape.name;
    const int64_t euler = shape.mesh.num_vertices() - CountEdges(shape.mesh.F) + shape.mesh.num_faces();
    EXPECT_EQ(euler, 2) << shape.name;
  }
  for (const SyntheticShape& shape : collection().shapes) {
    EXPECT_EQ(CountSelfIntersections(shape.mesh), 0) << shape.name;
  }

  // Triangle quality.
  double worst = 180.0, mean_of_means = 0.0, below20 = 0.0;
  for (const SyntheticShape& shape : collection().shapes) {
    const TriangleQuality q = MeasureTriangleQuality(shape.mesh);
    EXPECT_EQ(q.min_angle_deg, shape.quality.min_angle_deg) << shape.name;
    EXPECT_GE(q.min_angle_deg, 10.0) << shape.name << ": " << FormatTriangleQuality(q);
    EXPECT_LE(q.max_angle_deg, 150.0) << shape.name << ": " << FormatTriangleQuality(q);
    worst = std::min(worst, q.min_angle_deg);
    mean_of_means += q.mean_min_angle_deg;
    below20 += q.fraction_below_20deg;
  }
  const double n = static_cast<double>(collection().shapes.size());
  std::printf("triangle quality over %d shapes: worst min angle %.1f deg, mean min angle %.1f deg, %.4f%% of "
              "triangles with an angle under 20 deg\n",
              static_cast<int>(n), worst, mean_of_means / n, 100.0 * below20 / n);
  EXPECT_GE(mean_of_means / n, 40.0);
  EXPECT_LE(below20 / n, 0.005);
}

TEST_F(DefaultCollectionTest, PosesDifferAndLandmarkRowsCorrespond) {
  // Posed and rest positions of the same canonical points: a collection of near-copies would be useless.
  for (const SyntheticCategory& category : collection().categories) {
    absl::StatusOr<PosedShapeMap> rest = PosedShapeMap::Create(RestPose(category.category));
    ASSERT_TRUE(rest.ok());
    const double size = BoundingBoxDiagonal(collection().shapes[category.template_index].mesh);
    for (int i = 1; i < collection().options.shapes_per_category; ++i) {
      const SyntheticShape& shape = collection().shapes[category.template_index + i];
      absl::StatusOr<PosedShapeMap> posed = PosedShapeMap::Create(shape.pose);
      ASSERT_TRUE(posed.ok());
      double largest = 0.0;
      for (int64_t k = 0; k < category.landmarks.sphere.rows(); ++k) {
        const Vector3d u = category.landmarks.sphere.row(k).transpose();
        largest = std::max(largest, (posed->Map(u) - rest->Map(u)).norm());
      }
      EXPECT_GT(largest, 0.06 * size) << shape.name;
    }
  }

  // Row k of every shape's landmark list is the same body point.
  for (const SyntheticCategory& category : collection().categories) {
    const SyntheticShape& templ = collection().shapes[category.template_index];
    const double spacing = MeanEdgeLength(templ.mesh) * std::sqrt(templ.mesh.num_vertices() / 1000.0);
    for (int i = 1; i < collection().options.shapes_per_category; ++i) {
      const SyntheticShape& shape = collection().shapes[category.template_index + i];
      ASSERT_EQ(shape.landmark_to_vertex.size(), static_cast<size_t>(category.landmarks.rest.rows()));
      double worst = 0.0;
      for (size_t k = 0; k < shape.landmark_to_vertex.size(); ++k) {
        const int a = templ.landmark_to_vertex[k], b = shape.landmark_to_vertex[k];
        ASSERT_GE(b, 0);
        ASSERT_LT(b, shape.mesh.num_vertices());
        // On the rest pose both vertices lie within about one edge of the landmark, hence of each other.
        worst = std::max(worst, (templ.canonical_rest.row(a) - shape.canonical_rest.row(b)).norm());
      }
      // `spacing` is the edge length at 1000 vertices, the coarsest mesh the options allow.
      EXPECT_LT(worst, 1.5 * spacing) << shape.name;
    }
  }
}

TEST_F(DefaultCollectionTest, FilesAreWrittenQuicklyInTheLayoutAndReadBack) {
  const fs::path dir = FreshTempDir("layout");
  Stopwatch watch;
  ASSERT_TRUE(WriteSyntheticCollection(collection(), dir.string()).ok());
  const double write_seconds = watch.Seconds();
  std::printf("default collection: generated in %.2f s, written in %.2f s\n", generation_seconds_, write_seconds);
  // The budget is 10 s on two cores; the bound here is loose so that a loaded test machine does not flake.
  EXPECT_LT(generation_seconds_ + write_seconds, 30.0);
  const SyntheticCollection& c = collection();

  absl::StatusOr<std::string> manifest_text = ReadFileToString((dir / "collection.json").string());
  ASSERT_TRUE(manifest_text.ok());
  const nlohmann::json manifest = nlohmann::json::parse(*manifest_text);
  EXPECT_EQ(manifest["format"], "meshae-synthetic-collection");
  EXPECT_EQ(manifest["generator"]["seed"].get<uint64_t>(), c.options.seed);
  ASSERT_EQ(manifest["shapes"].size(), c.shapes.size());
  ASSERT_EQ(manifest["categories"].size(), c.categories.size());
  for (size_t i = 0; i < c.categories.size(); ++i) {
    const nlohmann::json& entry = manifest["categories"][i];
    EXPECT_EQ(entry["name"], ShapeCategoryName(c.categories[i].category));
    EXPECT_EQ(entry["template"], c.shapes[c.categories[i].template_index].name);
    EXPECT_EQ(entry["pose_parameters"].get<std::vector<std::string>>(),
              PoseParameterNames(c.categories[i].category));
    const auto landmarks = ReadCanonicalFile((dir / entry["landmarks"].get<std::string>()).string());
    ASSERT_EQ(landmarks.size(), static_cast<size_t>(c.categories[i].landmarks.sphere.rows()));
    for (size_t k = 0; k < landmarks.size(); ++k) {
      for (int d = 0; d < 3; ++d) {
        EXPECT_EQ(landmarks[k][d], c.categories[i].landmarks.sphere(k, d));
        EXPECT_EQ(landmarks[k][3 + d], c.categories[i].landmarks.rest(k, d));
      }
    }
  }

  for (size_t i = 0; i < c.shapes.size(); ++i) {
    const SyntheticShape& shape = c.shapes[i];
    const nlohmann::json& entry = manifest["shapes"][i];
    EXPECT_EQ(entry["name"], shape.name);
    EXPECT_EQ(entry["category"], ShapeCategoryName(shape.category()));
    EXPECT_EQ(entry["template"].get<bool>(), shape.is_template);
    EXPECT_EQ(entry["num_vertices"].get<int64_t>(), shape.mesh.num_vertices());
    EXPECT_EQ(entry["tessellation_seed"].get<uint64_t>(), shape.tessellation_seed);
    const std::vector<std::string>& names = PoseParameterNames(shape.category());
    ASSERT_EQ(entry["pose"].size(), names.size());
    for (size_t p = 0; p < names.size(); ++p) {
      EXPECT_EQ(entry["pose"][names[p]].get<double>(), shape.pose.parameters[p]);
    }

    // The mesh, exactly (17 significant digits round-trip a double).
    const std::string mesh_path = (dir / "shapes" / (shape.name + ".off")).string();
    EXPECT_EQ(entry["mesh"], absl::StrCat("shapes/", shape.name, ".off"));
    MeshReadOptions read_options;
    read_options.validation = ValidationPolicy::Strict();
    absl::StatusOr<TriMesh> read = ReadMesh(mesh_path, read_options);
    ASSERT_TRUE(read.ok()) << read.status();
    EXPECT_EQ(read->V, shape.mesh.V) << shape.name;
    EXPECT_EQ(read->F, shape.mesh.F) << shape.name;

    // Correspondences: one-based on disk.
    absl::StatusOr<std::vector<int>> vts = ReadVtsFile((dir / "corres" / (shape.name + ".vts")).string());
    ASSERT_TRUE(vts.ok()) << vts.status();
    EXPECT_EQ(*vts, shape.landmark_to_vertex) << shape.name;
    absl::StatusOr<std::string> raw_vts = ReadFileToString((dir / "corres" / (shape.name + ".vts")).string());
    ASSERT_TRUE(raw_vts.ok());
    EXPECT_EQ(raw_vts->substr(0, raw_vts->find('\n')), std::to_string(shape.landmark_to_vertex[0] + 1));

    const auto canonical = ReadCanonicalFile((dir / "canonical" / (shape.name + ".txt")).string());
    ASSERT_EQ(canonical.size(), static_cast<size_t>(shape.mesh.num_vertices()));
    for (size_t v = 0; v < canonical.size(); ++v) {
      for (int d = 0; d < 3; ++d) {
        ASSERT_EQ(canonical[v][d], shape.canonical(v, d)) << shape.name << " vertex " << v;
        ASSERT_EQ(canonical[v][3 + d], shape.canonical_rest(v, d)) << shape.name << " vertex " << v;
      }
    }
  }
  fs::remove_all(dir);
}

TEST_F(DefaultCollectionTest, SameSeedGivesByteIdenticalFiles) {
  absl::StatusOr<SyntheticCollection> again = GenerateSyntheticCollection();
  ASSERT_TRUE(again.ok()) << again.status();
  const fs::path first = FreshTempDir("determinism_a"), second = FreshTempDir("determinism_b");
  ASSERT_TRUE(WriteSyntheticCollection(collection(), first.string()).ok());
  ASSERT_TRUE(WriteSyntheticCollection(*again, second.string()).ok());
  const auto a = ReadTree(first), b = ReadTree(second);
  // The manifest, three files per shape, one landmark file per category.
  EXPECT_EQ(a.size(), 1 + 3 * collection().shapes.size() + collection().categories.size());
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [name, bytes] : a) {
    ASSERT_TRUE(b.count(name)) << name;
    EXPECT_TRUE(bytes == b.at(name)) << name << " differs between two runs with the same seed";
  }
  fs::remove_all(first);
  fs::remove_all(second);
}

// ----------------------------------------------------------------------------------------------------------------
// Small collections and single shapes.

TEST(SyntheticCollectionTest, DifferentSeedsGiveDifferentFiles) {
  absl::StatusOr<SyntheticCollection> one = GenerateSyntheticCollection(SmallOptions(1));
  absl::StatusOr<SyntheticCollection> two = GenerateSyntheticCollection(SmallOptions(2));
  ASSERT_TRUE(one.ok()) << one.status();
  ASSERT_TRUE(two.ok()) << two.status();
  const fs::path a_dir = FreshTempDir("seed_1"), b_dir = FreshTempDir("seed_2");
  ASSERT_TRUE(WriteSyntheticCollection(*one, a_dir.string()).ok());
  ASSERT_TRUE(WriteSyntheticCollection(*two, b_dir.string()).ok());
  const auto a = ReadTree(a_dir), b = ReadTree(b_dir);
  ASSERT_EQ(a.size(), b.size());
  int differing = 0;
  for (const auto& [name, bytes] : a) differing += bytes != b.at(name);
  // Everything differs except the landmark files, which depend on the category only.
  EXPECT_EQ(differing, static_cast<int>(a.size() - one->categories.size()));
  for (const SyntheticCategory& category : one->categories) {
    const std::string landmarks = absl::StrCat("canonical/", ShapeCategoryName(category.category), "_landmarks.txt");
    EXPECT_EQ(a.at(landmarks), b.at(landmarks));
  }
  fs::remove_all(a_dir);
  fs::remove_all(b_dir);
}

TEST(SyntheticCollectionTest, ShapesDoNotDependOnCollectionSizeOrThreads) {
  SyntheticCollectionOptions small = SmallOptions(7);
  small.shapes_per_category = 2;
  small.categories = {ShapeCategory::kStar};
  small.num_threads = 1;
  SyntheticCollectionOptions large = SmallOptions(7);
  large.num_threads = 2;
  absl::StatusOr<SyntheticCollection> a = GenerateSyntheticCollection(small);
  absl::StatusOr<SyntheticCollection> b = GenerateSyntheticCollection(large);
  ASSERT_TRUE(a.ok() && b.ok());
  const int star = b->categories[1].template_index;
  ASSERT_EQ(b->shapes[star].category(), ShapeCategory::kStar);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(a->shapes[i].name, b->shapes[star + i].name);
    EXPECT_EQ(a->shapes[i].mesh.V, b->shapes[star + i].mesh.V);
    EXPECT_EQ(a->shapes[i].mesh.F, b->shapes[star + i].mesh.F);
    EXPECT_EQ(a->shapes[i].landmark_to_vertex, b->shapes[star + i].landmark_to_vertex);
  }
}

TEST(SyntheticCollectionTest, TemplateVertexCountCanBeFixed) {
  SyntheticCollectionOptions options = SmallOptions(3);
  options.shapes_per_category = 2;
  options.template_vertices = 777;
  absl::StatusOr<SyntheticCollection> c = GenerateSyntheticCollection(options);
  ASSERT_TRUE(c.ok()) << c.status();
  for (const SyntheticCategory& category : c->categories) {
    EXPECT_EQ(c->shapes[category.template_index].mesh.num_vertices(), 777);
  }
}

TEST(SyntheticCollectionTest, InconsistentOptionsAreRejected) {
  auto rejected = [](const SyntheticCollectionOptions& options) {
    return GenerateSyntheticCollection(options).status().code() == absl::StatusCode::kInvalidArgument;
  };
  SyntheticCollectionOptions o;
  o.categories = {};
  EXPECT_TRUE(rejected(o));
  o = {};
  o.categories = {ShapeCategory::kWorm, ShapeCategory::kWorm};
  EXPECT_TRUE(rejected(o));
  o = {};
  o.min_vertices = 3000;
  o.max_vertices = 2000;
  EXPECT_TRUE(rejected(o));
  o = {};
  o.min_vertices = 4;
  EXPECT_TRUE(rejected(o));
  o = {};
  o.shapes_per_category = 0;
  EXPECT_TRUE(rejected(o));
  o = {};
  o.num_landmarks = 3;
  EXPECT_TRUE(rejected(o));
  o = {};
  o.template_vertices = 5;
  EXPECT_TRUE(rejected(o));
}

TEST(SyntheticShapeTest, SamePoseInTwoTessellationsIsTheSameSurface) {
  for (ShapeCategory category : AllShapeCategories()) {
    const ShapePose pose = RandomPose(category, 11);
    absl::StatusOr<SyntheticShape> coarse = GenerateSyntheticShape(pose, 1200, 1);
    absl::StatusOr<SyntheticShape> fine = GenerateSyntheticShape(pose, 3500, 2);
    ASSERT_TRUE(coarse.ok()) << coarse.status();
    ASSERT_TRUE(fine.ok()) << fine.status();
    EXPECT_EQ(coarse->mesh.num_vertices(), 1200);
    EXPECT_EQ(fine->mesh.num_vertices(), 3500);
    const double edge = MeanEdgeLength(coarse->mesh);
    const std::vector<double> fine_to_coarse = NearestDistances(fine->mesh.V, coarse->mesh.V);
    const std::vector<double> coarse_to_fine = NearestDistances(coarse->mesh.V, fine->mesh.V);
    const double hausdorff = std::max(*std::max_element(fine_to_coarse.begin(), fine_to_coarse.end()),
                                      *std::max_element(coarse_to_fine.begin(), coarse_to_fine.end()));
    double mean = 0.0;
    for (double d : fine_to_coarse) mean += d / fine_to_coarse.size();
    std::printf("%s: vertex Hausdorff %.4f, mean fine->coarse %.4f, coarse edge %.4f, size %.3f\n",
                ShapeCategoryName(category), hausdorff, mean, edge, BoundingBoxDiagonal(fine->mesh));
    // Vertices of one mesh lie on the other's surface, within about a vertex spacing of its vertices.
    EXPECT_LT(hausdorff, 1.5 * edge) << ShapeCategoryName(category);
    EXPECT_LT(mean, 0.5 * edge) << ShapeCategoryName(category);
    EXPECT_LT(hausdorff, 0.03 * BoundingBoxDiagonal(fine->mesh)) << ShapeCategoryName(category);
  }
}

TEST(SyntheticShapeTest, TessellationSeedChangesConnectivityNotSurface) {
  const ShapePose pose = RandomPose(ShapeCategory::kQuadruped, 5);
  absl::StatusOr<SyntheticShape> a = GenerateSyntheticShape(pose, 1500, 10);
  absl::StatusOr<SyntheticShape> b = GenerateSyntheticShape(pose, 1500, 11);
  absl::StatusOr<SyntheticShape> a_again = GenerateSyntheticShape(pose, 1500, 10);
  ASSERT_TRUE(a.ok() && b.ok() && a_again.ok());
  EXPECT_FALSE(a->mesh.F == b->mesh.F);
  EXPECT_FALSE(a->canonical == b->canonical);
  EXPECT_EQ(a->mesh.V, a_again->mesh.V);
  EXPECT_EQ(a->mesh.F, a_again->mesh.F);
  EXPECT_TRUE(a->name.empty());
  EXPECT_TRUE(a->landmark_to_vertex.empty());
}

TEST(SyntheticShapeTest, GroundTruthMapMatchesGeometryOfTheSamePose) {
  // Two tessellations of one pose: the canonical map must send each vertex to a vertex at the same place.
  for (ShapeCategory category : AllShapeCategories()) {
    const ShapePose pose = RandomPose(category, 23);
    absl::StatusOr<SyntheticShape> source = GenerateSyntheticShape(pose, 2500, 1);
    absl::StatusOr<SyntheticShape> target = GenerateSyntheticShape(pose, 1800, 2);
    ASSERT_TRUE(source.ok() && target.ok());
    absl::StatusOr<GroundTruthMap> map = GroundTruthCorrespondence(*source, *target);
    ASSERT_TRUE(map.ok());
    ASSERT_EQ(map->target_to_source.size(), static_cast<size_t>(target->mesh.num_vertices()));
    const double edge = MeanEdgeLength(target->mesh);
    double worst = 0.0, mean = 0.0;
    for (int64_t v = 0; v < target->mesh.num_vertices(); ++v) {
      const int s = map->target_to_source[v];
      ASSERT_GE(s, 0);
      ASSERT_LT(s, source->mesh.num_vertices());
      const double d = (target->mesh.V.row(v) - source->mesh.V.row(s)).norm();
      worst = std::max(worst, d);
      mean += d / target->mesh.num_vertices();
    }
    EXPECT_LT(worst, 1.5 * edge) << ShapeCategoryName(category);
    EXPECT_LT(mean, 0.5 * edge) << ShapeCategoryName(category);

    absl::StatusOr<GroundTruthMap> identity = GroundTruthCorrespondence(*target, *target);
    ASSERT_TRUE(identity.ok());
    for (int64_t v = 0; v < target->mesh.num_vertices(); ++v) ASSERT_EQ(identity->target_to_source[v], v);
  }
  absl::StatusOr<SyntheticShape> worm = GenerateSyntheticShape(RestPose(ShapeCategory::kWorm), 500, 1);
  absl::StatusOr<SyntheticShape> star = GenerateSyntheticShape(RestPose(ShapeCategory::kStar), 500, 1);
  ASSERT_TRUE(worm.ok() && star.ok());
  EXPECT_EQ(GroundTruthCorrespondence(*worm, *star).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(SyntheticShapeTest, MalformedRequestsAreRejected) {
  ShapePose pose = RestPose(ShapeCategory::kStar);
  pose.parameters.pop_back();
  EXPECT_EQ(GenerateSyntheticShape(pose, 1000, 1).status().code(), absl::StatusCode::kInvalidArgument);
  pose = RestPose(ShapeCategory::kStar);
  pose.parameters[0] = std::nan("");
  EXPECT_EQ(GenerateSyntheticShape(pose, 1000, 1).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(GenerateSyntheticShape(RestPose(ShapeCategory::kWorm), 5, 1).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(MakeCanonicalLandmarks(ShapeCategory::kWorm, 2).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(SyntheticShapeTest, LandmarksDependOnCategoryAndCountOnly) {
  absl::StatusOr<CanonicalLandmarks> a = MakeCanonicalLandmarks(ShapeCategory::kQuadruped, 300);
  absl::StatusOr<CanonicalLandmarks> b = MakeCanonicalLandmarks(ShapeCategory::kQuadruped, 300);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->sphere, b->sphere);
  EXPECT_EQ(a->sphere.rows(), 300);
  for (int64_t k = 0; k < a->sphere.rows(); ++k) EXPECT_NEAR(a->sphere.row(k).norm(), 1.0, 1e-12);
}

TEST(ReadVtsFileTest, RejectsWhatIsNotAOneBasedId) {
  const fs::path dir = FreshTempDir("vts");
  fs::create_directories(dir);
  const std::string good = (dir / "good.vts").string(), zero = (dir / "zero.vts").string();
  ASSERT_TRUE(WriteFileAtomically(good, "3\n1\n2\n").ok());
  ASSERT_TRUE(WriteFileAtomically(zero, "3\n0\n").ok());
  absl::StatusOr<std::vector<int>> ids = ReadVtsFile(good);
  ASSERT_TRUE(ids.ok());
  EXPECT_EQ(*ids, (std::vector<int>{2, 0, 1}));
  EXPECT_EQ(ReadVtsFile(zero).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ReadVtsFile((dir / "missing.vts").string()).status().code(), absl::StatusCode::kNotFound);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace meshae
