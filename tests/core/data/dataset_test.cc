#include "core/data/dataset.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/data/dataset_ground_truth.h"
#include "core/data/synthetic_collection.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/primitives.h"

namespace meshae {
namespace {

namespace fs = std::filesystem;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

// ----------------------------------------------------------------------------------------------------------------
// Fixtures on disk: tiny directories in the layouts LoadDataset recognises, written fresh for each test.

class TempDir {
 public:
  explicit TempDir(const std::string& name)
      : path_(fs::temp_directory_path() / absl::StrCat("meshae_dataset_test_", name, "_", getpid())) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }
  std::string str() const { return path_.string(); }

 private:
  fs::path path_;
};

void WriteText(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path) << text;
}

void WriteMeshOrDie(const fs::path& path, const TriMesh& mesh) {
  fs::create_directories(path.parent_path());
  ASSERT_TRUE(WriteMesh(path.string(), mesh).ok()) << path;
}

std::string VtsText(const std::vector<int>& zero_based) {
  std::string text;
  for (int v : zero_based) absl::StrAppend(&text, v + 1, "\n");
  return text;
}

std::string FaustName(int id) { return absl::StrFormat("tr_reg_%03d", id); }

// shapes/tr_reg_000..099.off (12-vertex icospheres), corres/<name>.vts listing vertices 0..9, and two test pairs.
void WriteFaustStyle(const fs::path& root, int count = 100) {
  const TriMesh mesh = MakeIcosphere(0);
  for (int id = 0; id < count; ++id) {
    WriteMeshOrDie(root / "shapes" / (FaustName(id) + ".off"), mesh);
    WriteText(root / "corres" / (FaustName(id) + ".vts"), VtsText({0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
  }
  WriteText(root / "corres" / "sampleID.vts", VtsText({0, 1, 2}));  // as in FAUST_r: not a shape
  WriteText(root / "test_pairs.txt", "tr_reg_000\ttr_reg_001\ntr_reg_002 tr_reg_007\n");
}

std::vector<std::string> Names(const Dataset& dataset, const std::vector<int>& indices) {
  std::vector<std::string> names;
  for (int i : indices) names.push_back(dataset.shapes[i].name);
  return names;
}

// ----------------------------------------------------------------------------------------------------------------
// Split rules on numbers alone.

TEST(DatasetSplitRules, FaustRulesOnIds) {
  std::vector<int> individuals_test, poses_test;
  for (int id = 0; id < 100; ++id) {
    if (!IsTrainUnknownIndividuals(id)) individuals_test.push_back(id);
    if (!IsTrainUnknownPoses(id)) poses_test.push_back(id);
  }
  ASSERT_EQ(individuals_test.size(), 20u);
  EXPECT_EQ(individuals_test.front(), 80);
  EXPECT_EQ(individuals_test.back(), 99);
  ASSERT_EQ(poses_test.size(), 20u);
  for (int id : poses_test) EXPECT_GE(id % 10, 8) << id;
}

TEST(DatasetSplitRules, GallopFrames) {
  int train = 0;
  for (int frame = 0; frame < 48; ++frame) train += IsTrainFrame(frame);
  EXPECT_EQ(train, 34);
  EXPECT_TRUE(IsTrainFrame(33));
  EXPECT_FALSE(IsTrainFrame(34));
}

TEST(DatasetSplitRules, TrailingNumber) {
  EXPECT_EQ(TrailingNumber("tr_reg_042"), 42);
  EXPECT_EQ(TrailingNumber("gallop-07"), 7);
  EXPECT_EQ(TrailingNumber("mesh"), std::nullopt);
  EXPECT_EQ(TrailingNumber("x12345678901"), std::nullopt);  // too long to be an id
}

// ----------------------------------------------------------------------------------------------------------------
// FAUST_r layout.

TEST(DatasetFaust, DetectsLayoutSplitsAndTemplate) {
  TempDir dir("faust");
  const fs::path root = dir.path() / "faust_r";
  WriteFaustStyle(root);
  absl::StatusOr<Dataset> dataset = LoadDataset(root.string());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  EXPECT_EQ(dataset->layout, DatasetLayout::kFaustR);
  EXPECT_EQ(dataset->ground_truth, GroundTruthKind::kVtsRows);
  ASSERT_EQ(dataset->shapes.size(), 100u);
  ASSERT_EQ(dataset->categories.size(), 1u);
  EXPECT_EQ(dataset->categories[0].name, "faust_r");
  EXPECT_EQ(dataset->shapes[dataset->categories[0].template_shape].name, "tr_reg_000");
  EXPECT_EQ(dataset->SplitNames(), (std::vector<std::string>{"unknown-individuals", "unknown-poses", "all"}));

  absl::StatusOr<const DatasetSplit*> individuals = dataset->Split("unknown-individuals");
  ASSERT_TRUE(individuals.ok());
  ASSERT_EQ((*individuals)->train.size(), 80u);
  ASSERT_EQ((*individuals)->test.size(), 20u);
  EXPECT_EQ(dataset->shapes[(*individuals)->train.back()].name, "tr_reg_079");
  EXPECT_EQ(dataset->shapes[(*individuals)->test.front()].name, "tr_reg_080");

  absl::StatusOr<const DatasetSplit*> poses = dataset->Split("unknown-poses");
  ASSERT_TRUE(poses.ok());
  ASSERT_EQ((*poses)->train.size(), 80u);
  ASSERT_EQ((*poses)->test.size(), 20u);
  const std::vector<std::string> poses_test = Names(*dataset, (*poses)->test);
  EXPECT_EQ(poses_test[0], "tr_reg_008");
  EXPECT_EQ(poses_test[1], "tr_reg_009");
  EXPECT_EQ(poses_test[2], "tr_reg_018");
  for (int s : (*poses)->test) EXPECT_GE(*dataset->shapes[s].number % 10, 8);

  absl::StatusOr<std::vector<ShapePair>> pairs = LoadTestPairs(*dataset);
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  ASSERT_EQ(pairs->size(), 2u);
  EXPECT_EQ((*pairs)[1].source, "tr_reg_002");
  EXPECT_EQ((*pairs)[1].target, "tr_reg_007");
}

TEST(DatasetFaust, UnknownSplitListsValidNames) {
  TempDir dir("faust_split");
  WriteFaustStyle(dir.path(), 12);
  absl::StatusOr<Dataset> dataset = LoadDataset(dir.str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  absl::StatusOr<const DatasetSplit*> split = dataset->Split("frames");
  ASSERT_EQ(split.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(split.status().message(), HasSubstr("frames"));
  EXPECT_THAT(split.status().message(), HasSubstr("unknown-individuals, unknown-poses, all"));
}

TEST(DatasetFaust, WithoutCorresHasNoGroundTruth) {
  TempDir dir("faust_nogt");
  WriteMeshOrDie(dir.path() / "shapes" / "a.off", MakeIcosphere(0));
  WriteMeshOrDie(dir.path() / "shapes" / "b.off", MakeIcosphere(0));
  absl::StatusOr<Dataset> dataset = LoadDataset(dir.str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  EXPECT_EQ(dataset->ground_truth, GroundTruthKind::kNone);
  EXPECT_EQ(dataset->SplitNames(), std::vector<std::string>{"all"});  // names carry no numbers
  EXPECT_EQ(DenseTemplateToShapeMap(*dataset, 1).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(LoadTestPairs(*dataset).status().code(), absl::StatusCode::kNotFound);
}

// ----------------------------------------------------------------------------------------------------------------
// Dense extension of sparse .vts rows.

// Template: a 5x5-vertex grid; the shape: the same grid with its vertices in reverse order (so every map is a
// visible permutation). The template's .vts lists only some vertices.
struct SparseFixture {
  TempDir dir{"sparse"};
  TriMesh template_mesh = MakeGrid(4, 4);
  TriMesh shape_mesh;
  std::vector<int> template_rows = {0, 4, 12, 20, 24, 7, 12};  // vertex 12 twice: the first row (2) wins
  std::vector<int> shape_rows;                                 // row k of the shape: the same point

  SparseFixture() {
    const int n = static_cast<int>(template_mesh.num_vertices());
    shape_mesh.V = template_mesh.V.colwise().reverse();
    shape_mesh.F = template_mesh.F.unaryExpr([n](int v) { return n - 1 - v; });
    for (int v : template_rows) shape_rows.push_back(n - 1 - v);
    // Mark row 6 (template vertex 12 listed again) to a different shape vertex: the first row must win.
    shape_rows[6] = 0;
    WriteMeshOrDie(dir.path() / "shapes" / "t_000.off", template_mesh);
    WriteMeshOrDie(dir.path() / "shapes" / "t_001.off", shape_mesh);
    WriteText(dir.path() / "corres" / "t_000.vts", VtsText(template_rows));
    WriteText(dir.path() / "corres" / "t_001.vts", VtsText(shape_rows));
  }
};

TEST(DatasetGroundTruth, SparseRowsExtendToNearestListedVertex) {
  SparseFixture f;
  absl::StatusOr<Dataset> dataset = LoadDataset(f.dir.str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  ASSERT_EQ(dataset->TemplateOf(1), 0);
  absl::StatusOr<TemplateToShapeMap> map = DenseTemplateToShapeMap(*dataset, 1);
  ASSERT_TRUE(map.ok()) << map.status();
  ASSERT_EQ(map->template_to_shape.size(), 25u);
  EXPECT_EQ(map->template_shape, 0);
  EXPECT_EQ(map->shape, 1);

  // Listed vertices map through their (first) row exactly.
  EXPECT_EQ(map->template_to_shape[0], 24);
  EXPECT_EQ(map->template_to_shape[4], 20);
  EXPECT_EQ(map->template_to_shape[12], 12);
  EXPECT_EQ(map->template_to_shape[7], 17);
  // Unlisted ones take the row of the nearest listed template vertex, found here by an independent search.
  const std::set<int> listed(f.template_rows.begin(), f.template_rows.end());
  for (int v = 0; v < 25; ++v) {
    if (listed.count(v)) continue;
    int best = -1;
    double best_d = 1e300;
    for (int u : f.template_rows) {
      const double d = (f.template_mesh.V.row(u) - f.template_mesh.V.row(v)).squaredNorm();
      if (d < best_d - 1e-12) best_d = d, best = u;
    }
    const int row = static_cast<int>(std::find(f.template_rows.begin(), f.template_rows.end(), best) -
                                     f.template_rows.begin());
    EXPECT_EQ(map->template_to_shape[v], f.shape_rows[row]) << "template vertex " << v;
  }
  // Vertex 1 at (0.25, 0): nearest listed vertex 0 (distance 0.25), so it maps where vertex 0 maps.
  EXPECT_EQ(map->template_to_shape[1], 24);
}

TEST(DatasetGroundTruth, TemplateToItselfIsIdentity) {
  SparseFixture f;
  absl::StatusOr<Dataset> dataset = LoadDataset(f.dir.str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  absl::StatusOr<TemplateToShapeMap> map = DenseTemplateToShapeMap(*dataset, 0);
  ASSERT_TRUE(map.ok()) << map.status();
  for (int v = 0; v < 25; ++v) EXPECT_EQ(map->template_to_shape[v], v);
}

TEST(DatasetGroundTruth, PairsAreTheVtsRows) {
  SparseFixture f;
  absl::StatusOr<Dataset> dataset = LoadDataset(f.dir.str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  absl::StatusOr<CorrespondingVertices> pairs = GroundTruthPairs(*dataset, 0, 1, f.template_mesh, f.shape_mesh);
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  EXPECT_EQ(pairs->source_vertices, f.template_rows);
  EXPECT_EQ(pairs->target_vertices, f.shape_rows);
}

TEST(DatasetGroundTruth, NearestRowsTiesToLowestIndex) {
  VertexMatrix points(1, 3), candidates(3, 3);
  points << 0, 0, 0;
  candidates << 1, 0, 0, -1, 0, 0, 0, 2, 0;
  EXPECT_THAT(NearestRows(points, candidates), ElementsAre(0));
}

// ----------------------------------------------------------------------------------------------------------------
// Hostile .vts content.

class DatasetVtsErrors : public ::testing::Test {
 protected:
  DatasetVtsErrors() : dir_("vts_errors") {
    WriteMeshOrDie(dir_.path() / "shapes" / "s_000.off", MakeIcosphere(0));  // 12 vertices
    WriteMeshOrDie(dir_.path() / "shapes" / "s_001.off", MakeIcosphere(0));
    WriteText(dir_.path() / "corres" / "s_000.vts", "1\n2\n3\n");
  }
  absl::Status MapWithShapeVts(const std::string& text, const GroundTruthOptions& options = {}) {
    WriteText(dir_.path() / "corres" / "s_001.vts", text);
    absl::StatusOr<Dataset> dataset = LoadDataset(dir_.str());
    if (!dataset.ok()) return dataset.status();
    return DenseTemplateToShapeMap(*dataset, 1, options).status();
  }
  TempDir dir_;
};

TEST_F(DatasetVtsErrors, NonNumeric) {
  const absl::Status status = MapWithShapeVts("1\n2\nabc\n");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("s_001.vts:3"));
}

TEST_F(DatasetVtsErrors, ZeroAndNegative) {
  absl::Status status = MapWithShapeVts("1\n0\n3\n");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("s_001.vts:2"));
  status = MapWithShapeVts("-4\n2\n3\n");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("s_001.vts:1"));
}

TEST_F(DatasetVtsErrors, BeyondVertexCount) {
  const absl::Status status = MapWithShapeVts("1\n2\n13\n");  // one-based 13 = vertex 12 of a 12-vertex mesh
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("s_001.vts:3"));
  EXPECT_THAT(status.message(), HasSubstr("12 vertices"));
  EXPECT_TRUE(MapWithShapeVts("1\n2\n12\n").ok());
}

TEST_F(DatasetVtsErrors, RowCountMismatch) {
  const absl::Status status = MapWithShapeVts("1\n2\n");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("s_001.vts has 2 rows"));
}

TEST_F(DatasetVtsErrors, MissingFileNamesPath) {
  absl::StatusOr<Dataset> dataset = LoadDataset(dir_.str());  // s_001.vts not written
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  const absl::Status status = DenseTemplateToShapeMap(*dataset, 1).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(status.message(), HasSubstr("s_001.vts"));
}

TEST_F(DatasetVtsErrors, HugeFileCapped) {
  GroundTruthOptions options;
  options.max_vts_bytes = 64;
  std::string big;
  for (int i = 0; i < 100; ++i) big += "1\n";
  EXPECT_EQ(MapWithShapeVts(big, options).code(), absl::StatusCode::kResourceExhausted);
}

// ----------------------------------------------------------------------------------------------------------------
// GALLOP layout.

void WriteGallopStyle(const fs::path& root) {
  for (int frame : {0, 1, 33, 34, 47}) {
    WriteMeshOrDie(root / "horse" / absl::StrFormat("gallop-%02d.obj", frame), MakeIcosphere(1));
  }
  for (int frame : {0, 40}) {
    WriteMeshOrDie(root / "camel" / absl::StrFormat("gallop-%02d.obj", frame), MakeIcosphere(0));
  }
  WriteText(root / "landmarks_horse_camel_sr.txt", "# not a mesh\n0 0\n");
  fs::create_directories(root / "empty");  // folders without meshes are not categories
}

TEST(DatasetGallop, CategoriesTemplatesFramesAndIdentity) {
  TempDir dir("gallop");
  WriteGallopStyle(dir.path());
  absl::StatusOr<Dataset> dataset = LoadDataset(dir.str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  EXPECT_EQ(dataset->layout, DatasetLayout::kGallop);
  EXPECT_EQ(dataset->ground_truth, GroundTruthKind::kIdentity);
  ASSERT_EQ(dataset->shapes.size(), 7u);
  ASSERT_EQ(dataset->categories.size(), 2u);
  EXPECT_EQ(dataset->categories[0].name, "camel");  // folders in name order
  EXPECT_EQ(dataset->categories[1].name, "horse");
  EXPECT_EQ(dataset->shapes[dataset->categories[1].template_shape].name, "horse_gallop-00");
  EXPECT_EQ(dataset->categories[1].shapes.size(), 5u);

  absl::StatusOr<const DatasetSplit*> frames = dataset->Split("frames");
  ASSERT_TRUE(frames.ok()) << frames.status();
  EXPECT_EQ(Names(*dataset, (*frames)->train),
            (std::vector<std::string>{"camel_gallop-00", "horse_gallop-00", "horse_gallop-01", "horse_gallop-33"}));
  EXPECT_EQ(Names(*dataset, (*frames)->test),
            (std::vector<std::string>{"camel_gallop-40", "horse_gallop-34", "horse_gallop-47"}));

  absl::StatusOr<int> horse34 = dataset->ShapeIndex("horse_gallop-34");
  ASSERT_TRUE(horse34.ok());
  absl::StatusOr<TemplateToShapeMap> map = DenseTemplateToShapeMap(*dataset, *horse34);
  ASSERT_TRUE(map.ok()) << map.status();
  ASSERT_EQ(map->template_to_shape.size(), 42u);
  for (int v = 0; v < 42; ++v) EXPECT_EQ(map->template_to_shape[v], v);

  const TriMesh horse = MakeIcosphere(1), camel = MakeIcosphere(0);
  absl::StatusOr<CorrespondingVertices> pairs = GroundTruthPairs(*dataset, *horse34, *horse34 + 1, horse, horse);
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  EXPECT_EQ(pairs->source_vertices.size(), 42u);
  EXPECT_EQ(pairs->source_vertices, pairs->target_vertices);
  // Across animals there is no ground truth.
  EXPECT_EQ(GroundTruthPairs(*dataset, 0, *horse34, camel, horse).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(DatasetGallop, IdentityNeedsEqualVertexCounts) {
  TempDir dir("gallop_counts");
  WriteMeshOrDie(dir.path() / "horse" / "gallop-00.obj", MakeIcosphere(1));
  WriteMeshOrDie(dir.path() / "horse" / "gallop-01.obj", MakeIcosphere(0));
  absl::StatusOr<Dataset> dataset = LoadDataset(dir.str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  const absl::Status status = DenseTemplateToShapeMap(*dataset, 1).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("42"));
  EXPECT_THAT(status.message(), HasSubstr("12"));
}

// ----------------------------------------------------------------------------------------------------------------
// Flat layout (camel_remeshed).

TEST(DatasetFlat, CategoryFromNameAndNoGroundTruth) {
  TempDir dir("flat");
  for (int i = 1; i <= 3; ++i) {
    WriteMeshOrDie(dir.path() / absl::StrFormat("camel-gallop-%02d.off", i), MakeIcosphere(0));
  }
  WriteText(dir.path() / "SOURCE.md", "not a mesh\n");
  absl::StatusOr<Dataset> dataset = LoadDataset(dir.str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  EXPECT_EQ(dataset->layout, DatasetLayout::kFlat);
  ASSERT_EQ(dataset->categories.size(), 1u);
  EXPECT_EQ(dataset->categories[0].name, "camel");
  EXPECT_EQ(dataset->shapes[dataset->categories[0].template_shape].name, "camel-gallop-01");
  const absl::Status status = DenseTemplateToShapeMap(*dataset, 1).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(status.message(), HasSubstr("no ground-truth"));
}

// ----------------------------------------------------------------------------------------------------------------
// The synthetic collection.

class DatasetSynthetic : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    SyntheticCollectionOptions options;
    options.seed = 5;
    options.categories = {ShapeCategory::kWorm, ShapeCategory::kStar};
    options.shapes_per_category = 4;
    options.min_vertices = 800;
    options.max_vertices = 1100;
    options.num_landmarks = 150;
    absl::StatusOr<SyntheticCollection> collection = GenerateSyntheticCollection(options);
    ASSERT_TRUE(collection.ok()) << collection.status();
    collection_ = new SyntheticCollection(*std::move(collection));
    dir_ = new TempDir("synthetic");
    ASSERT_TRUE(WriteSyntheticCollection(*collection_, dir_->str()).ok());
  }
  static void TearDownTestSuite() {
    delete dir_;
    delete collection_;
  }
  static SyntheticCollection* collection_;
  static TempDir* dir_;
};
SyntheticCollection* DatasetSynthetic::collection_ = nullptr;
TempDir* DatasetSynthetic::dir_ = nullptr;

TEST_F(DatasetSynthetic, ManifestGivesCategoriesTemplatesAndDefaultSplit) {
  absl::StatusOr<Dataset> dataset = LoadDataset(dir_->str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  EXPECT_EQ(dataset->layout, DatasetLayout::kSynthetic);
  EXPECT_EQ(dataset->ground_truth, GroundTruthKind::kCanonical);
  ASSERT_EQ(dataset->shapes.size(), 8u);
  ASSERT_EQ(dataset->categories.size(), 2u);
  EXPECT_EQ(dataset->categories[0].name, "worm");
  EXPECT_EQ(dataset->shapes[dataset->categories[0].template_shape].name, "worm_000");
  EXPECT_EQ(dataset->shapes[dataset->categories[1].template_shape].name, "star_000");
  EXPECT_EQ(dataset->SplitNames(), (std::vector<std::string>{"default", "all"}));
  const DatasetSplit& split = **dataset->Split("default");
  // 4 per category: template + 2 more train (75% rounded up = 3), 1 test.
  EXPECT_EQ(Names(*dataset, split.train),
            (std::vector<std::string>{"worm_000", "worm_001", "worm_002", "star_000", "star_001", "star_002"}));
  EXPECT_EQ(Names(*dataset, split.test), (std::vector<std::string>{"worm_003", "star_003"}));
}

TEST_F(DatasetSynthetic, DenseMapMatchesGeneratorGroundTruth) {
  absl::StatusOr<Dataset> dataset = LoadDataset(dir_->str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  for (int s : {1, 3, 5}) {
    const SyntheticShape& shape = collection_->shapes[s];
    const SyntheticShape& tmpl = collection_->shapes[dataset->TemplateOf(s)];
    absl::StatusOr<TemplateToShapeMap> map = DenseTemplateToShapeMap(*dataset, s);
    ASSERT_TRUE(map.ok()) << map.status();
    absl::StatusOr<GroundTruthMap> expected = GroundTruthCorrespondence(/*source=*/shape, /*target=*/tmpl);
    ASSERT_TRUE(expected.ok());
    EXPECT_EQ(map->template_to_shape, expected->target_to_source) << shape.name;
  }
}

TEST_F(DatasetSynthetic, PairsAreLandmarkRows) {
  absl::StatusOr<Dataset> dataset = LoadDataset(dir_->str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  const SyntheticShape& a = collection_->shapes[1];
  const SyntheticShape& b = collection_->shapes[2];
  absl::StatusOr<CorrespondingVertices> pairs = GroundTruthPairs(*dataset, 1, 2, a.mesh, b.mesh);
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  EXPECT_EQ(pairs->source_vertices, a.landmark_to_vertex);
  EXPECT_EQ(pairs->target_vertices, b.landmark_to_vertex);
}

// ----------------------------------------------------------------------------------------------------------------
// meshae_dataset.json.

TEST(DatasetManifest, DescribesOwnData) {
  TempDir dir("manifest_own");
  WriteMeshOrDie(dir.path() / "meshes" / "a.ply", MakeIcosphere(0));
  WriteMeshOrDie(dir.path() / "meshes" / "b.ply", MakeIcosphere(0));
  WriteMeshOrDie(dir.path() / "meshes" / "c.ply", MakeIcosphere(0));
  WriteText(dir.path() / "gt" / "a.txt", "0\n1\n2\n");
  WriteText(dir.path() / "gt" / "b.txt", "2\n1\n0\n");
  WriteText(dir.path() / "gt" / "c.txt", "5\n6\n7\n");
  WriteText(dir.path() / "pairs.txt", "# comment\na b\n");
  WriteText(dir.path() / "meshae_dataset.json", R"({
    "format": "meshae-dataset", "format_version": 1,
    "shapes": [
      {"name": "a", "mesh": "meshes/a.ply", "category": "dog", "correspondences": "gt/a.txt"},
      {"name": "b", "mesh": "meshes/b.ply", "category": "dog", "correspondences": "gt/b.txt"},
      {"name": "c", "mesh": "meshes/c.ply", "category": "dog", "correspondences": "gt/c.txt"}
    ],
    "categories": [{"name": "dog", "template": "b"}],
    "vts_index_base": 0,
    "splits": {"mine": {"train": ["b", "a"], "test": ["c"]}},
    "default_split": "mine",
    "test_pairs": "pairs.txt"
  })");
  absl::StatusOr<Dataset> dataset = LoadDataset(dir.str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  EXPECT_EQ(dataset->layout, DatasetLayout::kManifest);
  EXPECT_EQ(dataset->ground_truth, GroundTruthKind::kVtsRows);
  EXPECT_EQ(dataset->shapes[dataset->categories[0].template_shape].name, "b");
  EXPECT_EQ(dataset->SplitNames(), (std::vector<std::string>{"mine", "all"}));
  EXPECT_EQ(Names(*dataset, dataset->splits[0].train), (std::vector<std::string>{"a", "b"}));
  absl::StatusOr<TemplateToShapeMap> map = DenseTemplateToShapeMap(*dataset, 2);  // c from template b
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ(map->template_to_shape[2], 5);  // zero-based rows: b's row 0 is vertex 2, c's row 0 vertex 5
  EXPECT_EQ(map->template_to_shape[0], 7);
  absl::StatusOr<std::vector<ShapePair>> pairs = LoadTestPairs(*dataset);
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  ASSERT_EQ(pairs->size(), 1u);
}

TEST(DatasetManifest, OverridesDetectedTemplate) {
  TempDir dir("manifest_override");
  WriteFaustStyle(dir.path(), 20);
  WriteText(dir.path() / "meshae_dataset.json",
            absl::StrCat(R"({"format": "meshae-dataset", "format_version": 1,
                             "categories": [{"name": ")",
                         dir.path().filename().string(), R"(", "template": "tr_reg_005"}]})"));
  absl::StatusOr<Dataset> dataset = LoadDataset(dir.str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  EXPECT_EQ(dataset->layout, DatasetLayout::kFaustR);
  EXPECT_EQ(dataset->shapes[dataset->categories[0].template_shape].name, "tr_reg_005");
  EXPECT_TRUE(dataset->Split("unknown-poses").ok());
}

TEST(DatasetManifest, RefusesMistakes) {
  TempDir dir("manifest_bad");
  WriteFaustStyle(dir.path(), 3);
  auto load_with = [&](const std::string& json) {
    WriteText(dir.path() / "meshae_dataset.json", json);
    return LoadDataset(dir.str()).status();
  };
  const std::string head = R"({"format": "meshae-dataset", "format_version": 1, )";
  absl::Status status = load_with(head + R"("ground_truht": "vts"})");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("ground_truht"));
  status = load_with(head + R"("categories": [{"name": "nope", "template": "tr_reg_000"}]})");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  status = load_with(head + R"("splits": {"x": {"train": ["tr_reg_999"]}}})");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("tr_reg_999"));
  status = load_with(head + R"("layout": "mystery"})");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(load_with("{not json").code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(load_with(R"({"format_version": 1})").code(), absl::StatusCode::kInvalidArgument);
}

// ----------------------------------------------------------------------------------------------------------------
// Directory-level errors.

TEST(DatasetErrors, MissingDirectoryNamesPath) {
  const absl::Status status = LoadDataset("/nonexistent/meshae/dataset").status();
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(status.message(), HasSubstr("/nonexistent/meshae/dataset"));
}

TEST(DatasetErrors, EmptyDirectoryMatchesNoLayout) {
  TempDir dir("empty");
  const absl::Status status = LoadDataset(dir.str()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("no dataset layout"));
}

TEST(DatasetErrors, MalformedTestPairs) {
  TempDir dir("pairs_bad");
  WriteFaustStyle(dir.path(), 3);
  WriteText(dir.path() / "test_pairs.txt", "tr_reg_000 tr_reg_001\ntr_reg_000\n");
  absl::StatusOr<Dataset> dataset = LoadDataset(dir.str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  absl::Status status = LoadTestPairs(*dataset).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("test_pairs.txt:2"));
  WriteText(dir.path() / "test_pairs.txt", "tr_reg_000 tr_reg_050\n");
  status = LoadTestPairs(*dataset).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("tr_reg_050"));
}

TEST(DatasetErrors, BadShapeIndex) {
  TempDir dir("bad_index");
  WriteFaustStyle(dir.path(), 2);
  absl::StatusOr<Dataset> dataset = LoadDataset(dir.str());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  EXPECT_EQ(LoadShapeMesh(*dataset, 2).status().code(), absl::StatusCode::kOutOfRange);
  EXPECT_EQ(DenseTemplateToShapeMap(*dataset, -1).status().code(), absl::StatusCode::kOutOfRange);
  EXPECT_EQ(dataset->ShapeIndex("nope").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace meshae
