// HealthStatuses: what grpc.health.v1 answers for the server, the serving service and each model, as versions are
// published, refused and removed.
#include "server/health_reporter.h"

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "core/data/dataset.h"
#include "core/service/model_trainer.h"
#include "core/service/training_request.h"
#include "core/spectral/operator_cache.h"
#include "tests/testing/scratch_dir.h"
#include "tests/testing/small_collection.h"

namespace meshae::server {
namespace {

class HealthReporterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string data = scratch_.Sub("data");
    ASSERT_TRUE(meshae::testing::WriteSmallCollection(data, {ShapeCategory::kStar}).ok());
    const Dataset dataset = LoadDataset(data).value();
    TrainingRequest request;
    request.k1 = 12;
    request.k2 = 10;
    OperatorCache cache;
    trained_ = TrainModel(dataset, ResolveTraining(request, dataset).value(), cache).value();
    root_ = scratch_.Sub("store");
    store_ = ModelStore::Open(root_).value();
  }

  void Publish(const std::string& name) {
    ModelManifest manifest = trained_.manifest;
    manifest.name = name;
    ASSERT_TRUE(store_->Publish(manifest, trained_.basis_or_null(), trained_.write_files).ok());
  }

  meshae::testing::ScratchDir scratch_{"health_reporter_test"};
  TrainedModel trained_;
  std::string root_;
  std::unique_ptr<ModelStore> store_;
};

TEST_F(HealthReporterTest, AModelWhoseNewestVersionIsRefusedIsNotServing) {
  Publish("alpha");
  Publish("alpha");
  Publish("beta");
  auto statuses = HealthStatuses(*store_, /*taking_calls=*/true);
  EXPECT_TRUE(statuses.at(""));
  EXPECT_TRUE(statuses.at("meshae.v1.Meshae"));
  EXPECT_TRUE(statuses.at("meshae.v1.Meshae/alpha"));
  EXPECT_TRUE(statuses.at("meshae.v1.Meshae/beta"));

  // A damaged version 3 of alpha (the newest on disk) and a model gamma with nothing servable.
  std::filesystem::create_directories(root_ + "/alpha/3");
  std::filesystem::create_directories(root_ + "/gamma/1");
  ASSERT_TRUE(store_->Rescan().ok());
  statuses = HealthStatuses(*store_, true);
  EXPECT_FALSE(statuses.at("")) << "a model failed to load";
  EXPECT_TRUE(statuses.at("meshae.v1.Meshae")) << "the server still takes calls (alpha v2 serves)";
  EXPECT_FALSE(statuses.at("meshae.v1.Meshae/alpha"));
  EXPECT_TRUE(statuses.at("meshae.v1.Meshae/beta"));
  EXPECT_FALSE(statuses.at("meshae.v1.Meshae/gamma"));

  // An older refused version does not count against the newest good one.
  std::filesystem::remove_all(root_ + "/alpha/3");
  std::filesystem::remove_all(root_ + "/gamma");
  std::filesystem::create_directories(root_ + "/beta/0");  // not a version name: ignored
  ASSERT_TRUE(store_->Rescan().ok());
  statuses = HealthStatuses(*store_, true);
  EXPECT_TRUE(statuses.at(""));
  EXPECT_TRUE(statuses.at("meshae.v1.Meshae/alpha"));
  EXPECT_EQ(statuses.count("meshae.v1.Meshae/gamma"), 0u);

  // While it does not take calls (starting, draining), nothing is serving.
  for (const auto& [name, serving] : HealthStatuses(*store_, false)) EXPECT_FALSE(serving) << name;
}

}  // namespace
}  // namespace meshae::server
