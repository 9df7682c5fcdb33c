// What a data-parallel training does before its first step, split across ranks (docs/design.md section 14): the
// map network's operators and point maps (BuildLatentBasis) and the examples' operators and maps
// (BuildAutoencoderExamples) with BasisBuildOptions::parallel. Two ranks on loopback threads, axiomatic maps so
// that every map is really computed: both ranks end with the basis and examples one process builds, the two
// ranks together compute each operator once (their caches' misses add up to one process's), and a shape that
// cannot be read on rank 1 stops rank 0 too, naming rank 1 and the shape.
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/data/dataset.h"
#include "core/data/synthetic_collection.h"
#include "core/distributed/data_parallel.h"
#include "core/model/autoencoder_examples.h"
#include "core/model/basis_builder.h"
#include "core/spectral/operator_cache.h"
#include "tests/testing/rank_threads.h"

namespace meshae {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

struct Prepared {
  BuiltBasis built;
  std::vector<AutoencoderExample> examples;
  OperatorCacheStats stats;
};

class DataParallelPreparationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::path(::testing::TempDir()) / ("dp_preparation_test_" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    SyntheticCollectionOptions options;
    options.seed = 5;
    options.categories = {AllShapeCategories().front()};
    options.shapes_per_category = 5;
    options.min_vertices = 520;  // above the 500 samples axiomatic matching takes by default
    options.max_vertices = 650;
    options.num_landmarks = 64;
    absl::StatusOr<SyntheticCollection> collection = GenerateSyntheticCollection(options);
    ASSERT_TRUE(collection.ok()) << collection.status();
    ASSERT_TRUE(WriteSyntheticCollection(*collection, (*root_ / "data").string()).ok());
    absl::StatusOr<Dataset> dataset = LoadDataset((*root_ / "data").string());
    ASSERT_TRUE(dataset.ok()) << dataset.status();
    dataset_ = new Dataset(*std::move(dataset));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete dataset_;
    delete root_;
  }

  static std::vector<int> Train() { return dataset_->Split("default").value()->train; }

  // The basis and examples of Train() with a fresh cache over `cache_dir`, as rank `group` (null: one process).
  static absl::StatusOr<Prepared> Prepare(const Dataset& dataset, const std::string& cache_dir,
                                          std::shared_ptr<distributed::DataParallelGroup> group) {
    OperatorCacheOptions cache_options;
    cache_options.disk_directory = cache_dir;
    fs::create_directories(cache_dir);
    OperatorCache cache(cache_options);
    BasisBuildOptions build;
    build.k1 = 12;
    build.k2 = 10;
    build.template_k_eig = 32;
    build.maps = PointMapSource::kAxiomatic;
    build.cache = &cache;
    build.parallel = std::move(group);
    Prepared out;
    absl::StatusOr<BuiltBasis> built = BuildLatentBasis(dataset, Train(), build);
    if (!built.ok()) return built.status();
    out.built = *std::move(built);
    absl::StatusOr<std::vector<AutoencoderExample>> examples =
        BuildAutoencoderExamples(dataset, Train(), out.built.basis, build, cache);
    if (!examples.ok()) return examples.status();
    out.examples = *std::move(examples);
    out.stats = cache.stats();
    return out;
  }

  // Two ranks preparing `dataset` over one shared cache directory.
  static std::vector<absl::StatusOr<Prepared>> PrepareOnTwoRanks(const Dataset& dataset, const std::string& dir) {
    std::vector<absl::StatusOr<Prepared>> prepared(2, absl::UnknownError("not run"));
    const std::vector<absl::Status> results = testing::RunOnRanks(
        2,
        [&](const std::shared_ptr<distributed::DataParallelGroup>& group) {
          prepared[group->rank()] = Prepare(dataset, dir, group);
          return prepared[group->rank()].status();
        },
        /*timeout=*/60);
    for (int r = 0; r < 2; ++r) {
      if (prepared[r].ok() && !results[r].ok()) prepared[r] = results[r];  // a failed join
    }
    return prepared;
  }

  static fs::path* root_;
  static Dataset* dataset_;
};
fs::path* DataParallelPreparationTest::root_ = nullptr;
Dataset* DataParallelPreparationTest::dataset_ = nullptr;

double MaxDifference(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return std::numeric_limits<double>::infinity();
  return a.size() == 0 ? 0.0 : (a - b).cwiseAbs().maxCoeff();
}

TEST_F(DataParallelPreparationTest, TwoRanksBuildWhatOneProcessBuildsAndComputeEachOperatorOnce) {
  absl::StatusOr<Prepared> single = Prepare(*dataset_, (*root_ / "single-cache").string(), nullptr);
  ASSERT_TRUE(single.ok()) << single.status();
  ASSERT_GT(single->built.report.axiomatic_edges, 0);
  std::vector<absl::StatusOr<Prepared>> ranks = PrepareOnTwoRanks(*dataset_, (*root_ / "shared-cache").string());
  for (int r = 0; r < 2; ++r) ASSERT_TRUE(ranks[r].ok()) << "rank " << r << ": " << ranks[r].status();

  // Each operator once in the group: the ranks' computations add up to one process's, split between them.
  EXPECT_EQ(ranks[0]->stats.misses + ranks[1]->stats.misses, single->stats.misses);
  EXPECT_GT(ranks[0]->stats.misses, 0);
  EXPECT_GT(ranks[1]->stats.misses, 0);
  EXPECT_GT(ranks[1]->stats.disk_hits, 0) << "rank 1 never read rank 0's operators";
  EXPECT_EQ(ranks[0]->stats.rejected_entries + ranks[1]->stats.rejected_entries, 0);

  for (int r = 0; r < 2; ++r) {
    SCOPED_TRACE("rank " + std::to_string(r));
    const BuiltBasis& got = ranks[r]->built;
    EXPECT_EQ(got.report.edges, single->built.report.edges);
    EXPECT_EQ(got.report.axiomatic_edges, single->built.report.axiomatic_edges);  // counted over all edges
    EXPECT_EQ(got.report.shape_names, single->built.report.shape_names);
    ASSERT_EQ(got.basis.templates.size(), single->built.basis.templates.size());
    for (size_t t = 0; t < got.basis.templates.size(); ++t) {
      EXPECT_LT(MaxDifference(got.basis.templates[t].Ytilde, single->built.basis.templates[t].Ytilde), 1e-9);
    }
    EXPECT_LT(MaxDifference(got.basis.limit_eigenvalues, single->built.basis.limit_eigenvalues), 1e-9);
    ASSERT_EQ(ranks[r]->examples.size(), single->examples.size());
    for (size_t e = 0; e < single->examples.size(); ++e) {
      const AutoencoderExample& a = ranks[r]->examples[e];
      const AutoencoderExample& b = single->examples[e];
      EXPECT_EQ(a.name, b.name);
      EXPECT_LT(MaxDifference(a.Ytilde, b.Ytilde), 1e-9) << a.name;
      EXPECT_LT(MaxDifference(a.target, b.target), 1e-12) << a.name << ": the shared maps differ";
      EXPECT_LT(MaxDifference(a.xyz, b.xyz), 1e-12) << a.name;
    }
  }
}

TEST_F(DataParallelPreparationTest, AShapeRank1CannotReadStopsBothRanksNamingIt) {
  // A copy of the collection whose second training shape (network item 1: rank 1's) is not a mesh.
  const fs::path broken = *root_ / "broken";
  fs::remove_all(broken);
  fs::copy(*root_ / "data", broken, fs::copy_options::recursive);
  absl::StatusOr<Dataset> dataset = LoadDataset(broken.string());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  const DatasetShape& victim = dataset->shapes[Train()[1]];
  std::ofstream(victim.mesh_path, std::ios::trunc) << "this is not a mesh\n";

  std::vector<absl::StatusOr<Prepared>> ranks = PrepareOnTwoRanks(*dataset, (broken / "cache").string());
  ASSERT_FALSE(ranks[1].ok());
  EXPECT_THAT(ranks[1].status().message(), HasSubstr(victim.name));
  ASSERT_FALSE(ranks[0].ok()) << "rank 0 went on without rank 1's shape";
  EXPECT_TRUE(absl::IsAborted(ranks[0].status())) << ranks[0].status();
  EXPECT_THAT(ranks[0].status().message(), HasSubstr("rank 1"));
  EXPECT_THAT(ranks[0].status().message(), HasSubstr(victim.name));
}

}  // namespace
}  // namespace meshae
