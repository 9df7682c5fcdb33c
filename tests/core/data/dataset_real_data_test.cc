// LoadDataset on the real collections of ../shared/data, when they are there (skipped otherwise: the project's
// tests must pass without them). MESHAE_SHARED_DATA overrides the location.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/common/timer.h"
#include "core/data/dataset.h"
#include "core/data/dataset_ground_truth.h"

namespace meshae {
namespace {

namespace fs = std::filesystem;

std::string SharedData(const std::string& name) {
  const char* env = std::getenv("MESHAE_SHARED_DATA");
  return (fs::path(env != nullptr ? env : "/work/shared/data") / name).string();
}

#define SKIP_UNLESS_PRESENT(path) \
  if (!fs::is_directory(path)) GTEST_SKIP() << path << " not present"

TEST(DatasetRealData, FaustR) {
  const std::string path = SharedData("faust_r");
  SKIP_UNLESS_PRESENT(path);
  Stopwatch watch;
  absl::StatusOr<Dataset> dataset = LoadDataset(path);
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  std::printf("LoadDataset(%s): %.2f ms\n", path.c_str(), 1e3 * watch.Lap());
  EXPECT_EQ(dataset->layout, DatasetLayout::kFaustR);
  EXPECT_EQ(dataset->ground_truth, GroundTruthKind::kVtsRows);
  ASSERT_EQ(dataset->shapes.size(), 100u);
  EXPECT_EQ(dataset->shapes[dataset->TemplateOf(0)].name, "tr_reg_000");
  for (const char* name : {"unknown-individuals", "unknown-poses"}) {
    absl::StatusOr<const DatasetSplit*> split = dataset->Split(name);
    ASSERT_TRUE(split.ok()) << split.status();
    EXPECT_EQ((*split)->train.size(), 80u) << name;
    EXPECT_EQ((*split)->test.size(), 20u) << name;
  }
  absl::StatusOr<std::vector<ShapePair>> pairs = LoadTestPairs(*dataset);
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  EXPECT_EQ(pairs->size(), 300u);

  absl::StatusOr<TemplateToShapeMap> self = DenseTemplateToShapeMap(*dataset, 0);
  ASSERT_TRUE(self.ok()) << self.status();
  for (size_t v = 0; v < self->template_to_shape.size(); ++v) ASSERT_EQ(self->template_to_shape[v], int(v));

  // Another shape: every template vertex maps into the shape, and listed vertices map through their rows.
  absl::StatusOr<TriMesh> tmpl = LoadShapeMesh(*dataset, 0);
  absl::StatusOr<TriMesh> shape = LoadShapeMesh(*dataset, 37);
  ASSERT_TRUE(tmpl.ok() && shape.ok());
  watch.Reset();
  absl::StatusOr<TemplateToShapeMap> map = DenseTemplateToShapeMap(*dataset, 37, *tmpl, *shape);
  ASSERT_TRUE(map.ok()) << map.status();
  std::printf("DenseTemplateToShapeMap(tr_reg_037), meshes given: %.2f ms\n", 1e3 * watch.Lap());
  ASSERT_EQ(static_cast<int64_t>(map->template_to_shape.size()), tmpl->num_vertices());
  for (int t : map->template_to_shape) ASSERT_TRUE(t >= 0 && t < shape->num_vertices());
  absl::StatusOr<CorrespondingVertices> gt = GroundTruthPairs(*dataset, 0, 37, *tmpl, *shape);
  ASSERT_TRUE(gt.ok()) << gt.status();
  EXPECT_EQ(gt->source_vertices.size(), 5000u);
  EXPECT_EQ(map->template_to_shape[gt->source_vertices[0]], gt->target_vertices[0]);
}

// Every shape's .vts agrees with its mesh and with the template's row count: the whole ground truth is usable.
TEST(DatasetRealData, FaustRAllDenseMaps) {
  const std::string path = SharedData("faust_r");
  SKIP_UNLESS_PRESENT(path);
  absl::StatusOr<Dataset> dataset = LoadDataset(path);
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  absl::StatusOr<TriMesh> tmpl = LoadShapeMesh(*dataset, 0);
  ASSERT_TRUE(tmpl.ok()) << tmpl.status();
  Stopwatch watch;
  double read_seconds = 0.0;
  for (int s = 0; s < static_cast<int>(dataset->shapes.size()); ++s) {
    Stopwatch read;
    absl::StatusOr<TriMesh> shape = LoadShapeMesh(*dataset, s);
    read_seconds += read.Seconds();
    ASSERT_TRUE(shape.ok()) << shape.status();
    absl::StatusOr<TemplateToShapeMap> map = DenseTemplateToShapeMap(*dataset, s, *tmpl, *shape);
    ASSERT_TRUE(map.ok()) << map.status();
  }
  std::printf("100 dense maps: %.2f s total, of which mesh reads %.2f s\n", watch.Seconds(), read_seconds);
}

TEST(DatasetRealData, Gallop) {
  const std::string path = SharedData("gallop");
  SKIP_UNLESS_PRESENT(path);
  Stopwatch watch;
  absl::StatusOr<Dataset> dataset = LoadDataset(path);
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  std::printf("LoadDataset(%s): %.2f ms\n", path.c_str(), 1e3 * watch.Lap());
  EXPECT_EQ(dataset->layout, DatasetLayout::kGallop);
  ASSERT_EQ(dataset->shapes.size(), 144u);
  ASSERT_EQ(dataset->categories.size(), 3u);
  absl::StatusOr<const DatasetSplit*> frames = dataset->Split("frames");
  ASSERT_TRUE(frames.ok()) << frames.status();
  EXPECT_EQ((*frames)->train.size(), 3u * 34);
  EXPECT_EQ((*frames)->test.size(), 3u * 14);
  for (const DatasetCategory& category : dataset->categories) {
    EXPECT_EQ(dataset->shapes[category.template_shape].name, category.name + "_gallop-00");
  }
}

TEST(DatasetRealData, CamelRemeshed) {
  const std::string path = SharedData("camel_remeshed");
  SKIP_UNLESS_PRESENT(path);
  Stopwatch watch;
  absl::StatusOr<Dataset> dataset = LoadDataset(path);
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  std::printf("LoadDataset(%s): %.2f ms\n", path.c_str(), 1e3 * watch.Lap());
  EXPECT_EQ(dataset->layout, DatasetLayout::kFlat);
  ASSERT_EQ(dataset->shapes.size(), 10u);
  ASSERT_EQ(dataset->categories.size(), 1u);
  EXPECT_EQ(dataset->categories[0].name, "camel");
  EXPECT_EQ(DenseTemplateToShapeMap(*dataset, 1).status().code(), absl::StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace meshae
