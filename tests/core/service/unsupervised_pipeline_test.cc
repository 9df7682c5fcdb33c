// The unsupervised pipeline (core/service/model_trainer.h, `train_matcher`): a collection with no correspondence
// files at all goes in, one request trains a matcher, builds the basis on its maps, trains the autoencoder with
// the distance loss and gives back one model that carries the matcher. Checked here: the request resolves to
// that pipeline (and what does not apply is refused), the stages run in order and report progress, the
// autoencoder's loss falls, the published model encodes and decodes a held-out shape through its matcher closer
// to the input than the same network untrained (by Chamfer distance: no label is needed to score it either),
// cancellation stops the matcher stage, and a stopped job resumes both trainings from their checkpoints.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/data/dataset.h"
#include "core/data/synthetic_collection.h"
#include "core/mesh/normalization.h"
#include "core/model/autoencoder_examples.h"
#include "core/model/autoencoder_model.h"
#include "core/model/learned_matcher.h"
#include "core/nn/torch_runtime.h"
#include "core/service/codec_loader.h"
#include "core/service/latent_service.h"
#include "core/service/matcher_kind.h"
#include "core/service/model_trainer.h"
#include "core/service/training_request.h"
#include "core/spectral/operator_cache.h"
#include "core/store/model_store.h"
#include "tests/testing/scratch_dir.h"

namespace meshae {
namespace {

using Json = nlohmann::json;

// Writes a synthetic collection and takes every label out of it: no corres/, no canonical/, and the manifest names
// neither, so the dataset loads with ground truth "none".
void WriteUnlabelledCollection(const std::string& dir) {
  SyntheticCollectionOptions options;
  options.categories = {ShapeCategory::kQuadruped, ShapeCategory::kWorm};
  options.shapes_per_category = 6;
  options.min_vertices = 400;
  options.max_vertices = 520;
  options.num_landmarks = 100;
  ASSERT_TRUE(WriteSyntheticCollection(GenerateSyntheticCollection(options).value(), dir).ok());
  std::filesystem::remove_all(dir + "/corres");
  std::filesystem::remove_all(dir + "/canonical");
  std::ifstream in(dir + "/collection.json");
  Json manifest = Json::parse(in);
  in.close();
  for (Json& shape : manifest.at("shapes")) {
    shape.erase("correspondences");
    shape.erase("canonical");
  }
  std::ofstream(dir + "/collection.json") << manifest.dump(1);
}

TrainingRequest UnsupervisedRequest(int matcher_epochs, int epochs, const std::string& checkpoint_dir = "") {
  TrainingRequest r;
  r.kind = ModelKind::kAutoencoder;
  r.dataset_label = "unlabelled";
  r.maps = PointMapSource::kLearned;  // and no matcher: the pipeline trains one
  r.k1 = 16;
  r.k2 = 12;
  r.network.width = 16;
  r.network.blocks = 2;
  r.network.k_eig = 32;
  r.network.seed = 4;
  r.latent_features = 6;
  r.training.epochs = epochs;
  r.training.lr_step_epochs = 0;
  r.training.learning_rate = 3e-3;
  r.training.checkpoint_dir = checkpoint_dir;
  r.training.checkpoint_every = 1;
  r.learned_options_given = true;
  r.matcher.k = 20;
  r.matcher.wks_energies = 32;
  r.matcher.width = 32;
  r.matcher.blocks = 2;
  r.matcher.features = 32;
  r.matcher.dropout = false;
  r.matcher.seed = 5;
  r.matcher_training.epochs = matcher_epochs;
  r.matcher_training.shapes_per_step = 3;
  r.matcher_training.learning_rate = 2e-3;
  r.matcher_training.lr_step_epochs = 0;
  r.matcher_options_given = true;
  r.build.learned_match.zoomout_k_end = 30;
  r.build.learned_match.zoomout_samples = 200;
  return r;
}

// Symmetric mean nearest-vertex distance between two vertex sets (brute force: a few hundred vertices).
double Chamfer(const VertexMatrix& a, const VertexMatrix& b) {
  auto one_way = [](const VertexMatrix& from, const VertexMatrix& to) {
    double sum = 0;
    for (Eigen::Index i = 0; i < from.rows(); ++i) sum += std::sqrt((to.rowwise() - from.row(i)).rowwise().squaredNorm().minCoeff());
    return sum / static_cast<double>(from.rows());
  };
  return 0.5 * (one_way(a, b) + one_way(b, a));
}

// The collection for every test; the full pipeline's run only for the test that inspects it (ctest runs each test
// in its own process, so a suite-wide training would be paid once per test).
class UnsupervisedPipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    nn::ConfigureTorchThreads(1);  // the figures below were measured so
    scratch_ = new testing::ScratchDir("unsupervised_pipeline_test");
    WriteUnlabelledCollection(scratch_->Sub("data"));
    dataset_ = new Dataset(LoadDataset(scratch_->Sub("data")).value());
    cache_ = new OperatorCache();
  }
  static void TearDownTestSuite() {
    delete cache_;
    delete dataset_;
    delete scratch_;
  }

  static testing::ScratchDir* scratch_;
  static Dataset* dataset_;
  static OperatorCache* cache_;
};
testing::ScratchDir* UnsupervisedPipelineTest::scratch_ = nullptr;
Dataset* UnsupervisedPipelineTest::dataset_ = nullptr;
OperatorCache* UnsupervisedPipelineTest::cache_ = nullptr;

TEST_F(UnsupervisedPipelineTest, TheCollectionHasNoLabelsAndTheRequestResolvesToThePipeline) {
  EXPECT_EQ(dataset_->ground_truth, GroundTruthKind::kNone);
  const ModelTrainingSpec spec = ResolveTraining(UnsupervisedRequest(1, 1), *dataset_).value();
  EXPECT_TRUE(spec.train_matcher);
  EXPECT_EQ(spec.build.maps, PointMapSource::kLearned);
  EXPECT_EQ(spec.training.distance_loss_weight, 10);  // learned maps: the paper's lambda
  EXPECT_EQ(spec.matcher.width, 32);                  // the request's matcher, not the defaults
  EXPECT_EQ(spec.matcher_training.epochs, 1);

  // Without a maps choice a collection with no labels gets axiomatic maps, and no matcher stage.
  TrainingRequest implicit = UnsupervisedRequest(1, 1);
  implicit.maps.reset();
  implicit.matcher_options_given = false;
  const ModelTrainingSpec axiomatic = ResolveTraining(implicit, *dataset_).value();
  EXPECT_FALSE(axiomatic.train_matcher);
  EXPECT_EQ(axiomatic.build.maps, PointMapSource::kAxiomatic);
  // Matcher options where no matcher is trained are refused by name.
  implicit.matcher_options_given = true;
  const absl::Status refused = ResolveTraining(implicit, *dataset_).status();
  EXPECT_EQ(refused.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(refused.message().find("matcher options"), std::string::npos) << refused;
  // The matcher's options are checked as the matcher kind's are.
  TrainingRequest bad = UnsupervisedRequest(1, 1);
  bad.matcher_training.shapes_per_step = 1;
  EXPECT_NE(ResolveTraining(bad, *dataset_).status().message().find("shapes_per_step"), std::string::npos);
  // Ground-truth maps on it: refused, naming the missing correspondence.
  TrainingRequest gt = UnsupervisedRequest(1, 1);
  gt.maps = PointMapSource::kGroundTruth;
  gt.matcher_options_given = false;
  EXPECT_EQ(ResolveTraining(gt, *dataset_).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST_F(UnsupervisedPipelineTest, TrainsInOrderAndThePublishedModelBeatsTheUntrainedNetworkOnHeldOutShapes) {
  std::vector<std::string> stages;
  const ModelTrainingSpec trained_spec = ResolveTraining(UnsupervisedRequest(30, 40), *dataset_).value();
  const absl::StatusOr<TrainedModel> run = TrainModel(*dataset_, trained_spec, *cache_, [&](const ModelTrainingProgress& p) {
    if (stages.empty() || stages.back() != p.stage) stages.push_back(p.stage);
    return absl::OkStatus();
  });
  ASSERT_TRUE(run.ok()) << run.status();
  const TrainedModel& trained = *run;

  // The matcher first, then the basis on its maps, the examples and the autoencoder.
  const std::vector<std::string> expected_order = {"matcher-operators", "matcher-training", "operators", "maps",
                                                   "basis", "training"};
  std::vector<std::string> seen;
  for (const std::string& stage : stages) {
    if (std::find(expected_order.begin(), expected_order.end(), stage) != expected_order.end()) seen.push_back(stage);
  }
  seen.erase(std::unique(seen.begin(), seen.end()), seen.end());
  EXPECT_EQ(seen, expected_order);

  const Json config = Json::parse(trained.manifest.config_json);
  EXPECT_EQ(config.at("maps"), "learned");
  EXPECT_EQ(config.at("matcher").at("width"), 32);
  const Json training = Json::parse(trained.manifest.training_json);
  EXPECT_GT(training.at("learned_edges").get<int>(), 0);
  EXPECT_EQ(training.at("ground_truth_edges").get<int>(), 0);
  const Json& matcher_training = training.at("matcher");
  EXPECT_TRUE(matcher_training.at("trained_with_this_model").get<bool>());
  EXPECT_FALSE(matcher_training.at("labels_read").get<bool>());
  EXPECT_EQ(matcher_training.at("epoch_losses").size(), 30u);
  EXPECT_EQ(training.at("options").at("distance_loss_weight"), 10.0);
  EXPECT_EQ(training.at("options").at("distance_loss_form"), "squared");

  const std::vector<double>& losses = trained.training.epoch_losses;
  ASSERT_EQ(losses.size(), 40u);
  EXPECT_LT(losses.back(), 0.5 * losses.front()) << losses.front() << " -> " << losses.back();

  // Published, served, and scored on the held-out shapes.

  ModelStoreOptions store_options;
  store_options.check_loaded = [](const StoredModel& m) { return CheckStoredModelLoads(m); };
  std::unique_ptr<ModelStore> store = ModelStore::Open(scratch_->Sub("store"), store_options).value();
  ModelManifest manifest = trained.manifest;
  manifest.name = "unsupervised";
  const std::shared_ptr<const StoredModel> stored =
      store->Publish(manifest, trained.basis_or_null(), trained.write_files).value();
  const std::shared_ptr<const LearnedMatcher> matcher = LoadEmbeddedMatcher(*stored).value();
  ASSERT_NE(matcher, nullptr);

  OperatorCache cache;
  LatentService service(store.get(), &cache);
  const ModelTrainingSpec spec = ResolveTraining(UnsupervisedRequest(1, 1), *dataset_).value();
  const std::shared_ptr<AutoencoderModel> untrained =
      AutoencoderModel::Create(std::make_shared<const SavedBasis>(*trained.basis), spec.autoencoder).value();
  BasisBuildOptions build = spec.build;
  build.matcher = matcher;
  double trained_error = 0, untrained_error = 0, served_error = 0;
  const std::vector<int>& held_out = dataset_->splits.front().test;
  ASSERT_FALSE(held_out.empty());
  for (const int shape : held_out) {
    // The held-out shape mapped to its template by the model's own matcher, as Encode does.
    const PreparedShape prepared = PrepareShape(*dataset_, shape, *trained.basis, build, cache).value();
    const AutoencoderExample& e = prepared.example;
    auto reconstruct = [&](const LatentCodec& codec) {
      const Eigen::MatrixXd z = codec.Encode(*e.ops, e.Ytilde, e.xyz).value();
      return codec.Decode(e.template_index, z).value();
    };
    trained_error += Chamfer(reconstruct(*trained.autoencoder), e.xyz);
    untrained_error += Chamfer(reconstruct(*untrained), e.xyz);
    // Through the service: Encode matches the raw mesh with the carried matcher; Decode returns the caller's frame.
    const TriMesh mesh = LoadShapeMesh(*dataset_, shape).value();
    const EncodeResult encoded = service.Encode("unsupervised", 0, mesh, "", nullptr).value();
    EXPECT_EQ(encoded.template_category, dataset_->shapes[shape].category);
    const DecodeResult decoded =
        service.Decode(encoded.code, encoded.template_category, encoded.normalization, nullptr).value();
    TriMesh normalised = mesh;
    ASSERT_TRUE(NormalizeArea(normalised).ok());
    served_error += Chamfer(prepared.normalization.Apply(decoded.mesh.V), normalised.V);
  }
  // A tiny network after 320 steps (measured: 0.72 of the untrained error, through the service too).
  EXPECT_LT(trained_error, 0.8 * untrained_error) << "trained " << trained_error << ", untrained " << untrained_error;
  EXPECT_LT(served_error, 0.8 * untrained_error) << "served " << served_error << ", untrained " << untrained_error;
}

TEST_F(UnsupervisedPipelineTest, CancellingStopsTheMatcherStage) {
  const ModelTrainingSpec spec = ResolveTraining(UnsupervisedRequest(5, 1), *dataset_).value();
  std::string last_stage;
  const absl::StatusOr<TrainedModel> cancelled =
      TrainModel(*dataset_, spec, *cache_, [&](const ModelTrainingProgress& p) -> absl::Status {
        last_stage = p.stage;
        if (p.stage == "matcher-training") return absl::CancelledError("training cancelled");
        return absl::OkStatus();
      });
  EXPECT_EQ(cancelled.status().code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(last_stage, "matcher-training");
  // A spec that both gives a matcher and asks for one to be trained is refused, not silently resolved.
  ModelTrainingSpec both = spec;
  both.build.matcher = LearnedMatcher::Create(spec.matcher).value();
  EXPECT_EQ(TrainModel(*dataset_, both, *cache_).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(UnsupervisedPipelineTest, AStoppedJobResumesBothTrainingsFromTheirCheckpoints) {
  const std::string dir = scratch_->Sub("checkpoints");
  // Stopped in the autoencoder's second epoch: the matcher's checkpoint is complete, the autoencoder's at epoch 1.
  const ModelTrainingSpec first = ResolveTraining(UnsupervisedRequest(3, 3, dir), *dataset_).value();
  int autoencoder_steps = 0;
  const int steps_per_epoch = static_cast<int>(dataset_->splits.front().train.size());
  const absl::Status stopped =
      TrainModel(*dataset_, first, *cache_, [&](const ModelTrainingProgress& p) -> absl::Status {
        if (p.stage == "training" && ++autoencoder_steps > steps_per_epoch) return absl::AbortedError("stop");
        return absl::OkStatus();
      }).status();
  ASSERT_EQ(stopped.code(), absl::StatusCode::kAborted) << stopped;
  EXPECT_TRUE(std::filesystem::exists(dir + "/matcher/checkpoint.pt"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/checkpoint.pt"));

  TrainingRequest again = UnsupervisedRequest(3, 3, dir);
  again.training.resume = true;
  const TrainedModel resumed = TrainModel(*dataset_, ResolveTraining(again, *dataset_).value(), *cache_).value();
  const Json training = Json::parse(resumed.manifest.training_json);
  EXPECT_EQ(training.at("matcher").at("resumed_from_epoch"), 3);  // nothing of the matcher is trained again
  EXPECT_EQ(training.at("matcher").at("epochs_run"), 0);
  EXPECT_EQ(resumed.training.resumed_from_epoch, 1);
  EXPECT_EQ(resumed.training.epochs_run, 2);
}

}  // namespace
}  // namespace meshae
