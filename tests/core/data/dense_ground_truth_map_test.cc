// DenseGroundTruthMap on a small synthetic collection: the identity on a shape itself, agreement with
// DenseTemplateToShapeMap, the canonical rest-pose nearest-neighbour definition, the bound a round trip a -> b -> a
// obeys, and the refusal across categories.
#include "core/data/dataset_ground_truth.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <limits>
#include <map>
#include <numeric>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/data/dataset.h"
#include "core/data/synthetic_collection.h"

namespace meshae {
namespace {

namespace fs = std::filesystem;

class DenseGroundTruthMapTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::path(::testing::TempDir()) /
                        ("dense_gt_map_test_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    SyntheticCollectionOptions options;
    options.seed = 11;
    options.shapes_per_category = 3;
    options.min_vertices = 300;
    options.max_vertices = 500;
    options.num_landmarks = 64;
    options.num_threads = 2;
    absl::StatusOr<SyntheticCollection> collection = GenerateSyntheticCollection(options);
    ASSERT_TRUE(collection.ok()) << collection.status();
    collection_ = new SyntheticCollection(*std::move(collection));
    ASSERT_TRUE(WriteSyntheticCollection(*collection_, dir_->string()).ok());
    absl::StatusOr<Dataset> dataset = LoadDataset(dir_->string());
    ASSERT_TRUE(dataset.ok()) << dataset.status();
    dataset_ = new Dataset(*std::move(dataset));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dataset_;
    delete collection_;
    delete dir_;
  }

  static const Dataset& dataset() { return *dataset_; }
  // The in-memory shape behind dataset shape `index` (same name).
  static const SyntheticShape& Synthetic(int index) {
    const std::string& name = dataset_->shapes[index].name;
    for (const SyntheticShape& s : collection_->shapes) {
      if (s.name == name) return s;
    }
    ADD_FAILURE() << "no synthetic shape " << name;
    return collection_->shapes.front();
  }
  static TriMesh Mesh(int index) { return LoadShapeMesh(*dataset_, index).value(); }

  static fs::path* dir_;
  static SyntheticCollection* collection_;
  static Dataset* dataset_;
};
fs::path* DenseGroundTruthMapTest::dir_ = nullptr;
SyntheticCollection* DenseGroundTruthMapTest::collection_ = nullptr;
Dataset* DenseGroundTruthMapTest::dataset_ = nullptr;

TEST_F(DenseGroundTruthMapTest, DatasetIsCanonical) {
  EXPECT_EQ(dataset().ground_truth, GroundTruthKind::kCanonical);
  ASSERT_EQ(dataset().categories.size(), 3u);
  for (const DatasetCategory& c : dataset().categories) EXPECT_EQ(c.shapes.size(), 3u);
}

TEST_F(DenseGroundTruthMapTest, ShapeToItselfIsIdentity) {
  for (int s : {0, static_cast<int>(dataset().shapes.size()) - 1}) {
    const TriMesh mesh = Mesh(s);
    absl::StatusOr<std::vector<int>> map = DenseGroundTruthMap(dataset(), s, s, mesh, mesh);
    ASSERT_TRUE(map.ok()) << map.status();
    std::vector<int> identity(mesh.num_vertices());
    std::iota(identity.begin(), identity.end(), 0);
    EXPECT_EQ(*map, identity) << dataset().shapes[s].name;
  }
}

TEST_F(DenseGroundTruthMapTest, FromTemplateEqualsDenseTemplateToShapeMap) {
  for (const DatasetCategory& c : dataset().categories) {
    const TriMesh template_mesh = Mesh(c.template_shape);
    for (int s : c.shapes) {
      if (s == c.template_shape) continue;
      const TriMesh shape_mesh = Mesh(s);
      absl::StatusOr<std::vector<int>> map =
          DenseGroundTruthMap(dataset(), c.template_shape, s, template_mesh, shape_mesh);
      ASSERT_TRUE(map.ok()) << map.status();
      absl::StatusOr<TemplateToShapeMap> dense = DenseTemplateToShapeMap(dataset(), s, template_mesh, shape_mesh);
      ASSERT_TRUE(dense.ok()) << dense.status();
      EXPECT_EQ(dense->template_shape, c.template_shape);
      EXPECT_EQ(dense->shape, s);
      EXPECT_EQ(*map, dense->template_to_shape) << dataset().shapes[s].name;
      // The overload that reads the meshes agrees too.
      absl::StatusOr<TemplateToShapeMap> read = DenseTemplateToShapeMap(dataset(), s);
      ASSERT_TRUE(read.ok()) << read.status();
      EXPECT_EQ(read->template_to_shape, *map);
    }
  }
}

// Canonical ground truth: vertex v of `from` goes to the vertex of `to` nearest to it on the rest pose. Checked
// against the in-memory collection's rest coordinates by brute force, and against GroundTruthCorrespondence.
TEST_F(DenseGroundTruthMapTest, IsRestPoseNearestNeighbourInRangeAndOfLengthFrom) {
  for (const DatasetCategory& c : dataset().categories) {
    const int a = c.shapes[1], b = c.shapes[2];
    const TriMesh mesh_a = Mesh(a), mesh_b = Mesh(b);
    absl::StatusOr<std::vector<int>> map = DenseGroundTruthMap(dataset(), a, b, mesh_a, mesh_b);
    ASSERT_TRUE(map.ok()) << map.status();
    ASSERT_EQ(static_cast<int64_t>(map->size()), mesh_a.num_vertices());
    const SyntheticShape& sa = Synthetic(a);
    const SyntheticShape& sb = Synthetic(b);
    ASSERT_EQ(sa.canonical_rest.rows(), mesh_a.num_vertices());
    ASSERT_EQ(sb.canonical_rest.rows(), mesh_b.num_vertices());
    std::vector<int> distinct;
    for (int64_t v = 0; v < mesh_a.num_vertices(); ++v) {
      const int w = (*map)[v];
      ASSERT_GE(w, 0);
      ASSERT_LT(w, mesh_b.num_vertices());
      double best = std::numeric_limits<double>::infinity();
      for (int64_t u = 0; u < mesh_b.num_vertices(); ++u) {
        best = std::min(best, (sa.canonical_rest.row(v) - sb.canonical_rest.row(u)).squaredNorm());
      }
      EXPECT_LE((sa.canonical_rest.row(v) - sb.canonical_rest.row(w)).squaredNorm(), best + 1e-12)
          << "vertex " << v << " of " << dataset().shapes[a].name;
      distinct.push_back(w);
    }
    std::sort(distinct.begin(), distinct.end());
    distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
    // A map between two meshes of similar size covers a good part of the target (not everything collapsed).
    EXPECT_GT(distinct.size(), static_cast<size_t>(mesh_b.num_vertices() / 4));

    absl::StatusOr<GroundTruthMap> reference = GroundTruthCorrespondence(sb, sa);  // target = a: pull-back to b
    ASSERT_TRUE(reference.ok()) << reference.status();
    EXPECT_EQ(reference->target_to_source, *map);
  }
}

// a -> b -> a: with d(v) the rest distance from a's vertex v to its image in b, the image's own nearest vertex of
// a is at most d(v) away from it (v itself is a candidate), so the round trip lands within 2 d(v) of v.
TEST_F(DenseGroundTruthMapTest, RoundTripStaysNearOnRestPose) {
  const DatasetCategory& c = dataset().categories[0];
  const int a = c.shapes[1], b = c.shapes[2];
  const TriMesh mesh_a = Mesh(a), mesh_b = Mesh(b);
  const std::vector<int> ab = DenseGroundTruthMap(dataset(), a, b, mesh_a, mesh_b).value();
  const std::vector<int> ba = DenseGroundTruthMap(dataset(), b, a, mesh_b, mesh_a).value();
  ASSERT_EQ(static_cast<int64_t>(ba.size()), mesh_b.num_vertices());
  const VertexMatrix& ra = Synthetic(a).canonical_rest;
  const VertexMatrix& rb = Synthetic(b).canonical_rest;
  int fixed = 0;
  for (size_t v = 0; v < ab.size(); ++v) {
    const int back = ba[ab[v]];
    ASSERT_GE(back, 0);
    ASSERT_LT(back, mesh_a.num_vertices());
    const double d = (ra.row(v) - rb.row(ab[v])).norm();
    EXPECT_LE((ra.row(v) - ra.row(back)).norm(), 2 * d + 1e-12) << "vertex " << v;
    fixed += back == static_cast<int>(v);
  }
  // Many vertices come back to themselves exactly (independent tessellations of similar density).
  EXPECT_GT(fixed, static_cast<int>(ab.size()) / 10);
}

TEST_F(DenseGroundTruthMapTest, DifferentCategoriesAreRefused) {
  const int a = dataset().categories[0].shapes[1];
  const int b = dataset().categories[1].shapes[1];
  const TriMesh mesh_a = Mesh(a), mesh_b = Mesh(b);
  absl::StatusOr<std::vector<int>> map = DenseGroundTruthMap(dataset(), a, b, mesh_a, mesh_b);
  EXPECT_EQ(map.status().code(), absl::StatusCode::kInvalidArgument) << map.status();
  EXPECT_NE(map.status().message().find(dataset().shapes[a].name), std::string::npos) << map.status();
  // Templates of two categories too.
  const int ta = dataset().categories[0].template_shape, tb = dataset().categories[2].template_shape;
  EXPECT_EQ(DenseGroundTruthMap(dataset(), ta, tb, Mesh(ta), Mesh(tb)).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(DenseGroundTruthMapTest, BadShapeIndexIsAnError) {
  const TriMesh mesh = Mesh(0);
  const int n = static_cast<int>(dataset().shapes.size());
  EXPECT_FALSE(DenseGroundTruthMap(dataset(), n, 0, mesh, mesh).ok());
  EXPECT_FALSE(DenseGroundTruthMap(dataset(), 0, -1, mesh, mesh).ok());
}

}  // namespace
}  // namespace meshae
