// ResolveTraining: the one place a training request gets its defaults and its checks, whichever front end sent it.
#include "core/service/training_request.h"

#include <functional>
#include <string>

#include <gtest/gtest.h>

namespace meshae {
namespace {

// ResolveTraining reads only the layout, the ground truth and the splits of a dataset.
Dataset InMemoryDataset(DatasetLayout layout, GroundTruthKind ground_truth) {
  Dataset d;
  d.layout = layout;
  d.ground_truth = ground_truth;
  d.splits = {DatasetSplit{"default", {0, 1, 2}, {3}}, DatasetSplit{"empty", {}, {0}}};
  return d;
}

TrainingRequest Learned(ModelKind kind = ModelKind::kAutoencoder) {
  TrainingRequest r;
  r.kind = kind;
  return r;
}

TEST(TrainingRequestTest, TheDefaultsComeFromTheDatasetKind) {
  const Dataset faust = InMemoryDataset(DatasetLayout::kFaustR, GroundTruthKind::kVtsRows);
  const Dataset gallop = InMemoryDataset(DatasetLayout::kGallop, GroundTruthKind::kIdentity);
  const ModelTrainingSpec f = ResolveTraining(Learned(), faust).value();
  EXPECT_EQ(f.build.k1, 48);
  EXPECT_EQ(f.build.k2, 45);
  EXPECT_EQ(f.autoencoder.latent_features, 22);
  const ModelTrainingSpec g = ResolveTraining(Learned(), gallop).value();
  EXPECT_EQ(g.build.k1, 33);
  EXPECT_EQ(g.build.k2, 26);
  EXPECT_EQ(g.autoencoder.latent_features, 40);
  EXPECT_EQ(g.split, "default");  // the first split
  EXPECT_EQ(TrainingDefaultsFor(DatasetLayout::kManifest).k1, 48);  // every other layout: FAUST's

  // Global pooling widens F so that its one-row code is as large as the spectral one.
  const ModelTrainingSpec global = ResolveTraining(Learned(ModelKind::kGlobalPooling), gallop).value();
  EXPECT_EQ(global.autoencoder.pooling, PoolingKind::kGlobal);
  EXPECT_EQ(global.autoencoder.latent_features, 26 * 40);
  TrainingRequest given = Learned(ModelKind::kGlobalPooling);
  given.latent_features = 7;
  EXPECT_EQ(ResolveTraining(given, gallop).value().autoencoder.latent_features, 7);

  // k2 follows a smaller k1; the templates carry at least k1 eigenpairs.
  TrainingRequest small = Learned();
  small.k1 = 20;
  EXPECT_EQ(ResolveTraining(small, faust).value().build.k2, 20);
  TrainingRequest large;
  large.k1 = 300;
  EXPECT_GE(ResolveTraining(large, faust).value().build.template_k_eig, 300);
}

TEST(TrainingRequestTest, MapsAndTheDistanceLossFollowTheGroundTruth) {
  const Dataset labelled = InMemoryDataset(DatasetLayout::kFaustR, GroundTruthKind::kVtsRows);
  const Dataset unlabelled = InMemoryDataset(DatasetLayout::kFlat, GroundTruthKind::kNone);
  const ModelTrainingSpec gt = ResolveTraining(Learned(), labelled).value();
  EXPECT_EQ(gt.build.maps, PointMapSource::kGroundTruth);
  EXPECT_EQ(gt.training.distance_loss_weight, 0);
  const ModelTrainingSpec axiomatic = ResolveTraining(Learned(), unlabelled).value();
  EXPECT_EQ(axiomatic.build.maps, PointMapSource::kAxiomatic);
  EXPECT_EQ(axiomatic.training.distance_loss_weight, 10);
  TrainingRequest weighted = Learned();
  weighted.distance_loss_weight = 2.5;
  EXPECT_EQ(ResolveTraining(weighted, unlabelled).value().training.distance_loss_weight, 2.5);
  TrainingRequest gt_without = Learned();
  gt_without.maps = PointMapSource::kGroundTruth;
  EXPECT_EQ(ResolveTraining(gt_without, unlabelled).status().code(), absl::StatusCode::kFailedPrecondition);
  // A linear model's spec keeps the default network and training: they do not apply to it.
  TrainingRequest linear;
  linear.detail = "template";
  const ModelTrainingSpec l = ResolveTraining(linear, labelled).value();
  EXPECT_EQ(l.kind, ModelKind::kLinear);
  EXPECT_EQ(l.detail, "template");
}

TEST(TrainingRequestTest, WhatNeedsNoDatasetIsCheckedWithoutOne) {
  EXPECT_TRUE(CheckTrainingRequest(Learned()).ok());
  TrainingRequest detail = Learned();
  detail.detail = "template";
  EXPECT_EQ(CheckTrainingRequest(detail).code(), absl::StatusCode::kInvalidArgument);
  TrainingRequest scale = Learned();
  scale.training.augment_scale = 2;
  EXPECT_EQ(CheckTrainingRequest(scale).code(), absl::StatusCode::kInvalidArgument);
  TrainingRequest sizes;
  sizes.k1 = 10;
  sizes.k2 = 12;
  EXPECT_EQ(CheckTrainingRequest(sizes).code(), absl::StatusCode::kInvalidArgument);
  TrainingRequest linear;
  linear.training.epochs = 0;  // options of a learned kind are not a linear model's concern
  EXPECT_TRUE(CheckTrainingRequest(linear).ok());
}

TEST(TrainingRequestTest, EveryRefusalNamesTheOption) {
  const Dataset d = InMemoryDataset(DatasetLayout::kFaustR, GroundTruthKind::kVtsRows);
  auto refused = [&](const std::function<void(TrainingRequest&)>& change, const std::string& named) {
    TrainingRequest r = Learned();
    change(r);
    const absl::Status s = ResolveTraining(r, d).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << named;
    EXPECT_NE(s.message().find(named), std::string::npos) << s;
  };
  refused([](TrainingRequest& r) { r.k1 = 10; r.k2 = 12; }, "k2");
  refused([](TrainingRequest& r) { r.k1 = kMaxBasisSize + 1; }, "k1");
  refused([](TrainingRequest& r) { r.k1 = 0; }, "k1");
  refused([](TrainingRequest& r) { r.build.threads = 0; }, "threads");
  refused([](TrainingRequest& r) { r.split = "nosplit"; }, "nosplit");
  refused([](TrainingRequest& r) { r.split = "empty"; }, "no train shapes");
  refused([](TrainingRequest& r) { r.detail = "template"; }, "detail");
  refused([](TrainingRequest& r) { r.kind = ModelKind::kLinear; r.detail = "blurry"; }, "blurry");
  refused([](TrainingRequest& r) { r.kind = ModelKind::kLinear; r.learned_options_given = true; }, "linear");
  refused([](TrainingRequest& r) { r.network.width = 0; }, "width");
  refused([](TrainingRequest& r) { r.network.blocks = 65; }, "blocks");
  refused([](TrainingRequest& r) { r.network.dropout_probability = 1; }, "dropout_probability");
  refused([](TrainingRequest& r) { r.latent_features = 3; r.network.xyz_in_code = true; }, "xyz_in_code");
  refused([](TrainingRequest& r) { r.kind = ModelKind::kGlobalPooling; r.network.xyz_in_code = true; },
          "xyz_in_code");
  refused([](TrainingRequest& r) { r.training.epochs = 0; }, "epochs");
  refused([](TrainingRequest& r) { r.training.epochs = kMaxTrainingEpochs + 1; }, "epochs");
  refused([](TrainingRequest& r) { r.training.learning_rate = -1; }, "learning_rate");
  refused([](TrainingRequest& r) { r.training.lr_step_epochs = -1; }, "lr_step_epochs");
  refused([](TrainingRequest& r) { r.training.augment_scale = 2; }, "augment_scale");
  refused([](TrainingRequest& r) { r.training.weight_average_decay = 1; }, "weight_average_decay");
  refused([](TrainingRequest& r) { r.distance_loss_weight = -1; }, "distance_loss_weight");
  refused([](TrainingRequest& r) { r.training.resume = true; }, "resume");
}

}  // namespace
}  // namespace meshae
