// BuildLatentBasis on a small synthetic collection (3 categories, 4 shapes each, 520-650 vertices: above the 500
// ZoomOut samples that the template links' axiomatic matching takes by default): the
// network's size and edge split, the saved templates (Ytilde, operators, metric box, normalisation), the CLB
// constraint with and without category alignment, progress and cancellation, argument errors, and axiomatic maps
// on a flat dataset without ground truth.
#include "core/model/basis_builder.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <numeric>
#include <set>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/data/dataset.h"
#include "core/data/synthetic_collection.h"
#include "core/mesh/mesh_io.h"
#include "core/model/linear_codec_model.h"
#include "core/model/saved_basis.h"
#include "core/spectral/operator_cache.h"

namespace meshae {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr int kK1 = 12;
constexpr int kK2 = 10;

// One cache for the whole suite, so that the builds after the first reuse the operators (they are the same
// meshes under the same options).
OperatorCache& SharedCache() {
  static OperatorCache* cache = new OperatorCache();
  return *cache;
}

BasisBuildOptions SmallOptions() {
  BasisBuildOptions options;
  options.cache = &SharedCache();
  options.k1 = kK1;
  options.k2 = kK2;
  options.template_k_eig = 32;
  return options;
}

// Directed edges of the graph rule of core/fmap/map_network.h, counted from the category sizes alone: per category
// with m non-template shapes a ring (m edges for m >= 3, 1 for m == 2, none below) and a star of m edges, plus one
// edge per pair of templates; every undirected edge in both directions.
int ExpectedDirectedEdges(const std::vector<int>& non_template_counts) {
  int undirected = 0;
  for (int m : non_template_counts) undirected += (m >= 3 ? m : (m == 2 ? 1 : 0)) + m;
  const int c = static_cast<int>(non_template_counts.size());
  undirected += c * (c - 1) / 2;
  return 2 * undirected;
}

class BasisBuilderTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::path(::testing::TempDir()) / ("basis_builder_test_" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    fs::create_directories(*root_);
    SyntheticCollectionOptions options;
    options.seed = 3;
    options.shapes_per_category = 4;
    options.min_vertices = 520;
    options.max_vertices = 650;
    options.num_landmarks = 64;
    options.num_threads = 2;
    absl::StatusOr<SyntheticCollection> collection = GenerateSyntheticCollection(options);
    ASSERT_TRUE(collection.ok()) << collection.status();
    collection_ = new SyntheticCollection(*std::move(collection));
    ASSERT_TRUE(WriteSyntheticCollection(*collection_, Data()).ok());
    absl::StatusOr<Dataset> dataset = LoadDataset(Data());
    ASSERT_TRUE(dataset.ok()) << dataset.status();
    dataset_ = new Dataset(*std::move(dataset));

    absl::StatusOr<BuiltBasis> built = BuildLatentBasis(*dataset_, TrainShapes(), SmallOptions());
    ASSERT_TRUE(built.ok()) << built.status();
    built_ = new BuiltBasis(*std::move(built));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete built_;
    delete dataset_;
    delete collection_;
    delete root_;
  }

  static std::string Data() { return (*root_ / "synthetic").string(); }
  static std::string Sub(const std::string& name) { return (*root_ / name).string(); }
  static const Dataset& dataset() { return *dataset_; }
  static const BuiltBasis& built() { return *built_; }
  static std::vector<int> TrainShapes() { return dataset_->Split("default").value()->train; }
  static std::vector<int> NonTemplates(const std::vector<int>& shapes) {
    std::vector<int> out;
    for (int s : shapes) {
      if (dataset_->TemplateOf(s) != s) out.push_back(s);
    }
    return out;
  }
  // Non-template shapes per category of the network `names` (network order), categories in dataset order.
  static std::vector<int> NonTemplateCounts(const std::vector<std::string>& names) {
    std::vector<int> counts;
    for (const DatasetCategory& c : dataset_->categories) {
      int m = 0;
      bool present = false;
      for (const std::string& name : names) {
        const int s = dataset_->ShapeIndex(name).value();
        if (dataset_->shapes[s].category != c.name) continue;
        present = true;
        m += s != c.template_shape;
      }
      if (present) counts.push_back(m);
    }
    return counts;
  }

  static fs::path* root_;
  static SyntheticCollection* collection_;
  static Dataset* dataset_;
  static BuiltBasis* built_;
};
fs::path* BasisBuilderTest::root_ = nullptr;
SyntheticCollection* BasisBuilderTest::collection_ = nullptr;
Dataset* BasisBuilderTest::dataset_ = nullptr;
BuiltBasis* BasisBuilderTest::built_ = nullptr;

TEST_F(BasisBuilderTest, ParsesPointMapSources) {
  EXPECT_EQ(ParsePointMapSource("gt").value(), PointMapSource::kGroundTruth);
  EXPECT_EQ(ParsePointMapSource("axiomatic").value(), PointMapSource::kAxiomatic);
  EXPECT_STREQ(PointMapSourceName(PointMapSource::kGroundTruth), "gt");
  EXPECT_STREQ(PointMapSourceName(PointMapSource::kAxiomatic), "axiomatic");
  EXPECT_EQ(ParsePointMapSource("learned").value(), PointMapSource::kLearned);
  EXPECT_STREQ(PointMapSourceName(PointMapSource::kLearned), "learned");
  const absl::Status bad = ParsePointMapSource("telepathic").status();
  EXPECT_EQ(bad.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bad.message(), HasSubstr("axiomatic or learned"));
  // Learned maps need a matcher.
  BasisBuildOptions learned;
  learned.maps = PointMapSource::kLearned;
  const absl::Status no_matcher = CheckBasisBuildOptions(learned);
  EXPECT_EQ(no_matcher.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(no_matcher.message(), HasSubstr("matcher"));
}

TEST_F(BasisBuilderTest, GroundTruthNetworkShapeAndEdges) {
  const BasisBuildReport& report = built().report;
  const std::vector<int> train = TrainShapes();
  // Every requested shape in the network, in order; templates of the default split are already in it.
  ASSERT_GE(report.shape_names.size(), train.size());
  for (size_t i = 0; i < train.size(); ++i) EXPECT_EQ(report.shape_names[i], dataset().shapes[train[i]].name);
  EXPECT_EQ(report.shape_names.size(), train.size() + report.added_templates.size());
  EXPECT_TRUE(report.added_templates.empty());

  const int categories = static_cast<int>(dataset().categories.size());
  ASSERT_EQ(categories, 3);
  EXPECT_EQ(report.edges, ExpectedDirectedEdges(NonTemplateCounts(report.shape_names)));
  EXPECT_GT(report.edges, 0);
  EXPECT_EQ(report.ground_truth_edges + report.axiomatic_edges, report.edges);
  EXPECT_EQ(report.axiomatic_edges, categories * (categories - 1));  // only the template links
  EXPECT_TRUE(report.category_aligned);
  EXPECT_LE(report.clb_constraint_error, 1e-9 * static_cast<double>(report.shape_names.size()));
  EXPECT_GE(report.consistency_error, 0);
  EXPECT_EQ(report.w_eigenvalues.size(), kK1);
  // Category-aligned: each column's Rayleigh quotient under W (PSD), not sorted in general.
  EXPECT_TRUE(report.w_eigenvalues.allFinite());
  EXPECT_GE(report.w_eigenvalues.minCoeff(), -1e-9);
  EXPECT_GE(report.seconds.total, report.seconds.basis);

  const SavedBasisConfig& config = built().basis.config;
  EXPECT_EQ(config.k1, kK1);
  EXPECT_EQ(config.k2, kK2);
  EXPECT_EQ(config.maps, "gt");
  EXPECT_EQ(config.dataset, "synthetic");
  EXPECT_EQ(config.num_shapes, static_cast<int>(report.shape_names.size()));
  EXPECT_EQ(config.num_edges, report.edges);
  EXPECT_EQ(config.clb_constraint_error, report.clb_constraint_error);
  EXPECT_EQ(config.consistency_error, report.consistency_error);
  EXPECT_FALSE(config.created_utc.empty());
}

TEST_F(BasisBuilderTest, OneTemplatePerCategoryWithFiniteYtildeAndRichOperators) {
  const SavedBasis& basis = built().basis;
  EXPECT_TRUE(CheckSavedBasis(basis).ok());
  ASSERT_EQ(basis.templates.size(), dataset().categories.size());
  std::set<std::string> categories;
  for (const BasisTemplate& t : basis.templates) {
    categories.insert(t.category);
    const DatasetCategory* category = dataset().Category(t.category).value();
    EXPECT_EQ(t.shape_name, dataset().shapes[category->template_shape].name);
    EXPECT_EQ(basis.TemplateIndex(t.category).value(), static_cast<int>(&t - basis.templates.data()));
    EXPECT_EQ(t.Ytilde.rows(), kK1);
    EXPECT_EQ(t.Ytilde.cols(), kK2);
    EXPECT_TRUE(t.Ytilde.allFinite());
    EXPECT_GT(t.Ytilde.norm(), 0);
    EXPECT_GE(t.operators.k(), kK1);
    EXPECT_GE(t.operators.k(), SmallOptions().template_k_eig);
    EXPECT_EQ(t.operators.num_vertices(), t.mesh.num_vertices());
    EXPECT_GT(t.operators.grad_x.nonZeros(), 0) << t.category;
    EXPECT_GT(t.operators.grad_y.nonZeros(), 0) << t.category;

    // mesh = normalization.Apply(file V), and the metric box is the bounds of every shape of the category in
    // file coordinates (test shapes included).
    const TriMesh file_mesh = LoadShapeMesh(dataset(), category->template_shape).value();
    EXPECT_LE((t.normalization.Apply(file_mesh.V) - t.mesh.V).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_EQ(t.mesh.F, file_mesh.F);
    BoundingBox expected;
    for (int s : category->shapes) {
      const TriMesh mesh = LoadShapeMesh(dataset(), s).value();
      expected.Extend(mesh.V);
      for (int64_t v = 0; v < mesh.num_vertices(); ++v) {
        ASSERT_TRUE((mesh.V.row(v).array() >= t.metric_box.min.array()).all()) << dataset().shapes[s].name;
        ASSERT_TRUE((mesh.V.row(v).array() <= t.metric_box.max.array()).all()) << dataset().shapes[s].name;
      }
    }
    EXPECT_EQ(t.metric_box.min, expected.min) << t.category;
    EXPECT_EQ(t.metric_box.max, expected.max) << t.category;
  }
  EXPECT_EQ(categories.size(), basis.templates.size());
  // Limit eigenvalues: k2 of them, ascending, the first (constants) 0.
  ASSERT_EQ(basis.limit_eigenvalues.size(), kK2);
  EXPECT_EQ(basis.limit_eigenvalues[0], 0);
  EXPECT_TRUE(std::is_sorted(basis.limit_eigenvalues.data(), basis.limit_eigenvalues.data() + kK2));
  EXPECT_GT(basis.limit_eigenvalues[kK2 - 1], 0);
}

TEST_F(BasisBuilderTest, SavedBasisRoundTrips) {
  const std::string dir = Sub("basis_roundtrip");
  ASSERT_TRUE(WriteSavedBasis(built().basis, dir).ok());
  absl::StatusOr<SavedBasis> read = ReadSavedBasis(dir);
  ASSERT_TRUE(read.ok()) << read.status();
  const SavedBasis& basis = built().basis;
  EXPECT_EQ(read->config.k1, basis.config.k1);
  EXPECT_EQ(read->config.k2, basis.config.k2);
  EXPECT_EQ(read->config.num_edges, basis.config.num_edges);
  EXPECT_EQ(read->limit_eigenvalues, basis.limit_eigenvalues);
  ASSERT_EQ(read->templates.size(), basis.templates.size());
  for (size_t i = 0; i < basis.templates.size(); ++i) {
    EXPECT_EQ(read->templates[i].category, basis.templates[i].category);
    EXPECT_EQ(read->templates[i].shape_name, basis.templates[i].shape_name);
    EXPECT_EQ(read->templates[i].Ytilde, basis.templates[i].Ytilde);
    EXPECT_EQ(read->templates[i].mesh.V, basis.templates[i].mesh.V);
    EXPECT_EQ(read->templates[i].operators.evecs, basis.templates[i].operators.evecs);
    EXPECT_EQ(read->templates[i].metric_box.min, basis.templates[i].metric_box.min);
    EXPECT_EQ(read->templates[i].metric_box.max, basis.templates[i].metric_box.max);
  }
}

// The built basis serves the linear codec: a template encoded through its identity map and decoded with the
// template's detail comes back exactly; the plain decode stays close in the metric box.
TEST_F(BasisBuilderTest, BuiltBasisServesTheLinearCodec) {
  auto basis = std::make_shared<const SavedBasis>(built().basis);
  absl::StatusOr<LinearCodecModel> detailed = LinearCodecModel::Create(basis, CodecDetail::kTemplate);
  ASSERT_TRUE(detailed.ok()) << detailed.status();
  ASSERT_EQ(detailed->num_templates(), static_cast<int>(basis->templates.size()));
  for (int t = 0; t < detailed->num_templates(); ++t) {
    const BasisTemplate& tmpl = basis->templates[t];
    std::vector<int> identity(tmpl.mesh.num_vertices());
    std::iota(identity.begin(), identity.end(), 0);
    absl::StatusOr<Eigen::MatrixXd> Ytilde_s = detailed->ShapeBasis(t, tmpl.operators, identity);
    ASSERT_TRUE(Ytilde_s.ok()) << Ytilde_s.status();
    EXPECT_LE((*Ytilde_s - tmpl.Ytilde).cwiseAbs().maxCoeff(), 1e-8);
    absl::StatusOr<Eigen::MatrixXd> z = detailed->Encode(tmpl.operators, *Ytilde_s, tmpl.mesh.V);
    ASSERT_TRUE(z.ok()) << z.status();
    absl::StatusOr<VertexMatrix> decoded = detailed->Decode(t, *z);
    ASSERT_TRUE(decoded.ok()) << decoded.status();
    EXPECT_LE((*decoded - tmpl.mesh.V).cwiseAbs().maxCoeff(), 1e-8) << tmpl.category;
    const int shape = dataset().ShapeIndex(tmpl.shape_name).value();
    const VertexMatrix file_V = LoadShapeMesh(dataset(), shape).value().V;
    const ReconstructionError error =
        BoxNormalizedSquaredError(tmpl.normalization.Undo(*decoded), file_V, tmpl.metric_box).value();
    EXPECT_LE(error.sum, 1e-12);
  }
}

TEST_F(BasisBuilderTest, MissingTemplatesAreAdded) {
  const std::vector<int> requested = NonTemplates(TrainShapes());
  ASSERT_FALSE(requested.empty());
  absl::StatusOr<BuiltBasis> built = BuildLatentBasis(dataset(), requested, SmallOptions());
  ASSERT_TRUE(built.ok()) << built.status();
  std::vector<std::string> templates;
  for (const DatasetCategory& c : dataset().categories) templates.push_back(dataset().shapes[c.template_shape].name);
  std::vector<std::string> added = built->report.added_templates;
  std::sort(added.begin(), added.end());
  std::sort(templates.begin(), templates.end());
  EXPECT_EQ(added, templates);
  ASSERT_EQ(built->report.shape_names.size(), requested.size() + templates.size());
  for (size_t i = 0; i < requested.size(); ++i) {
    EXPECT_EQ(built->report.shape_names[i], dataset().shapes[requested[i]].name);
  }
  EXPECT_EQ(built->basis.templates.size(), dataset().categories.size());
  EXPECT_EQ(built->report.edges, ExpectedDirectedEdges(NonTemplateCounts(built->report.shape_names)));
}

TEST_F(BasisBuilderTest, JointSolveAlsoSatisfiesTheConstraint) {
  BasisBuildOptions options = SmallOptions();
  options.align_categories = false;
  absl::StatusOr<BuiltBasis> joint = BuildLatentBasis(dataset(), TrainShapes(), options);
  ASSERT_TRUE(joint.ok()) << joint.status();
  EXPECT_FALSE(joint->report.category_aligned);
  const double n = static_cast<double>(joint->report.shape_names.size());
  EXPECT_LE(joint->report.clb_constraint_error, 1e-9 * n);
  EXPECT_LE(built().report.clb_constraint_error, 1e-9 * n);
  EXPECT_EQ(joint->report.edges, built().report.edges);
  // Joint solve: the k1 smallest eigenvalues of W (PSD), ascending, the constants' 0 first.
  const Eigen::VectorXd& w = joint->report.w_eigenvalues;
  ASSERT_EQ(w.size(), kK1);
  EXPECT_TRUE(std::is_sorted(w.data(), w.data() + kK1));
  EXPECT_GE(w[0], -1e-9);
  EXPECT_LE(std::abs(w[0]), 1e-6 * std::max(1.0, w[kK1 - 1]));
  EXPECT_TRUE(CheckSavedBasis(joint->basis).ok());
}

TEST_F(BasisBuilderTest, ProgressCoversTheStagesAndCanCancel) {
  // A single category keeps this build small: template + 3 shapes.
  const DatasetCategory& category = dataset().categories[0];
  const std::vector<int> shapes = category.shapes;
  std::vector<BasisBuildProgress> seen;
  absl::StatusOr<BuiltBasis> built =
      BuildLatentBasis(dataset(), shapes, SmallOptions(), [&](const BasisBuildProgress& p) {
        seen.push_back(p);
        return absl::OkStatus();
      });
  ASSERT_TRUE(built.ok()) << built.status();
  std::map<std::string, std::vector<BasisBuildProgress>> by_stage;
  for (const BasisBuildProgress& p : seen) {
    EXPECT_GE(p.step, 1) << p.stage;
    EXPECT_LE(p.step, p.total) << p.stage;
    EXPECT_FALSE(p.item.empty()) << p.stage;
    by_stage[p.stage].push_back(p);
  }
  for (const char* stage : {"operators", "maps", "basis"}) EXPECT_TRUE(by_stage.count(stage)) << stage;
  EXPECT_EQ(static_cast<int64_t>(by_stage["operators"].size()), static_cast<int64_t>(shapes.size()));
  EXPECT_EQ(static_cast<int>(by_stage["maps"].size()), built->report.edges);
  for (const auto& [stage, steps] : by_stage) {
    for (size_t i = 0; i < steps.size(); ++i) {
      EXPECT_EQ(steps[i].step, static_cast<int64_t>(i + 1)) << stage;
      EXPECT_EQ(steps[i].total, steps.back().total) << stage;
    }
  }

  int maps_calls = 0;
  int basis_calls = 0;
  absl::StatusOr<BuiltBasis> cancelled =
      BuildLatentBasis(dataset(), shapes, SmallOptions(), [&](const BasisBuildProgress& p) {
        if (p.stage == "basis") ++basis_calls;
        if (p.stage != "maps") return absl::OkStatus();
        ++maps_calls;
        return absl::CancelledError("stop");
      });
  EXPECT_EQ(cancelled.status().code(), absl::StatusCode::kCancelled) << cancelled.status();
  EXPECT_EQ(maps_calls, 1);
  EXPECT_EQ(basis_calls, 0);
}

TEST_F(BasisBuilderTest, RefusesBadArguments) {
  const std::vector<int> train = TrainShapes();
  EXPECT_EQ(BuildLatentBasis(dataset(), {}, SmallOptions()).status().code(), absl::StatusCode::kInvalidArgument);

  std::vector<int> duplicate = {train[0], train[1], train[0]};
  const absl::Status dup = BuildLatentBasis(dataset(), duplicate, SmallOptions()).status();
  EXPECT_EQ(dup.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(dup.message(), HasSubstr(dataset().shapes[train[0]].name));

  const int n = static_cast<int>(dataset().shapes.size());
  EXPECT_EQ(BuildLatentBasis(dataset(), {0, n}, SmallOptions()).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(BuildLatentBasis(dataset(), {-1}, SmallOptions()).status().code(), absl::StatusCode::kInvalidArgument);

  BasisBuildOptions options = SmallOptions();
  options.k2 = options.k1 + 1;
  EXPECT_EQ(BuildLatentBasis(dataset(), train, options).status().code(), absl::StatusCode::kInvalidArgument);
  options = SmallOptions();
  options.k1 = 0;
  options.k2 = 0;
  EXPECT_EQ(BuildLatentBasis(dataset(), train, options).status().code(), absl::StatusCode::kInvalidArgument);
  options = SmallOptions();
  options.template_k_eig = options.k1 - 1;
  EXPECT_EQ(BuildLatentBasis(dataset(), train, options).status().code(), absl::StatusCode::kInvalidArgument);
}

// A flat directory of meshes: no ground truth. Ground-truth maps are refused; axiomatic maps match every edge.
TEST_F(BasisBuilderTest, FlatDatasetWithoutGroundTruth) {
  const fs::path flat = *root_ / "flat";
  fs::create_directories(flat);
  // Two worms: the template and one more (a network of one star edge, both directions).
  int written = 0;
  for (const SyntheticShape& s : collection_->shapes) {
    if (s.category() != collection_->shapes.front().category() || written == 2) continue;
    ASSERT_TRUE(WriteMesh((flat / (s.name + ".off")).string(), s.mesh).ok());
    ++written;
  }
  absl::StatusOr<Dataset> dataset = LoadDataset(flat.string());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  ASSERT_EQ(dataset->ground_truth, GroundTruthKind::kNone);
  ASSERT_EQ(dataset->shapes.size(), 2u);
  ASSERT_EQ(dataset->categories.size(), 1u);

  const absl::Status gt = BuildLatentBasis(*dataset, {0, 1}, SmallOptions()).status();
  EXPECT_EQ(gt.code(), absl::StatusCode::kFailedPrecondition) << gt;

  BasisBuildOptions options = SmallOptions();
  options.maps = PointMapSource::kAxiomatic;
  absl::StatusOr<BuiltBasis> built = BuildLatentBasis(*dataset, {1}, options);
  ASSERT_TRUE(built.ok()) << built.status();
  EXPECT_EQ(built->report.added_templates, std::vector<std::string>{dataset->shapes[0].name});
  EXPECT_EQ(built->report.edges, 2);
  EXPECT_EQ(built->report.axiomatic_edges, built->report.edges);
  EXPECT_EQ(built->report.ground_truth_edges, 0);
  EXPECT_FALSE(built->report.category_aligned);
  EXPECT_EQ(built->basis.config.maps, "axiomatic");
  ASSERT_EQ(built->basis.templates.size(), 1u);
  EXPECT_EQ(built->basis.templates[0].Ytilde.rows(), kK1);
  EXPECT_EQ(built->basis.templates[0].Ytilde.cols(), kK2);
  EXPECT_TRUE(built->basis.templates[0].Ytilde.allFinite());
  EXPECT_LE(built->report.clb_constraint_error, 1e-9 * 2);
}

}  // namespace
}  // namespace meshae
