// The learned matcher end to end, with no label read in training: trained through the pipeline on a synthetic
// collection, its loss falls and its maps beat the untrained network's on the collection's ground truth; it
// resumes from its checkpoint; it is stored without a basis, loads back bit for bit, and LatentService matches
// with it (method "learned" by default for a matcher model), refusing what it cannot do with a clear error.
#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "absl/strings/str_join.h"
#include "core/data/dataset.h"
#include "core/data/dataset_ground_truth.h"
#include "core/data/synthetic_collection.h"
#include "core/mesh/normalization.h"
#include "core/mesh/primitives.h"
#include "core/model/learned_matcher_internal.h"
#include "core/service/codec_loader.h"
#include "core/service/latent_service.h"
#include "core/service/matcher_kind.h"
#include "core/service/model_trainer.h"
#include "core/service/training_request.h"
#include "core/spectral/operator_cache.h"
#include "core/store/model_store.h"
#include "tests/testing/rank_threads.h"
#include "tests/testing/scratch_dir.h"

namespace meshae {
namespace {

MatcherConfig TinyMatcher() {
  MatcherConfig c;
  c.k = 20;
  c.wks_energies = 32;
  c.width = 32;
  c.blocks = 2;
  c.features = 32;
  c.dropout = false;
  c.seed = 5;
  return c;
}

TrainingRequest MatcherRequest(int epochs, const std::string& checkpoint_dir = "") {
  TrainingRequest r;
  r.kind = ModelKind::kMatcher;
  r.dataset_label = "synthetic";
  r.matcher = TinyMatcher();
  r.matcher_training.epochs = epochs;
  r.matcher_training.shapes_per_step = 3;
  r.matcher_training.learning_rate = 2e-3;
  r.matcher_training.lr_step_epochs = 0;
  r.matcher_training.checkpoint_dir = checkpoint_dir;
  r.matcher_options_given = true;
  return r;
}

// A store that loads every version completely before listing it, as the server's does.
std::unique_ptr<ModelStore> CheckedStore(const std::string& dir) {
  ModelStoreOptions options;
  options.check_loaded = [](const StoredModel& m) { return CheckStoredModelLoads(m); };
  return ModelStore::Open(dir, options).value();
}

class MatcherKindTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scratch_ = new testing::ScratchDir("matcher_kind_test");
    SyntheticCollectionOptions options;
    options.categories = {ShapeCategory::kQuadruped, ShapeCategory::kWorm};
    options.shapes_per_category = 6;
    options.min_vertices = 400;
    options.max_vertices = 520;
    options.num_landmarks = 100;
    ASSERT_TRUE(WriteSyntheticCollection(GenerateSyntheticCollection(options).value(), scratch_->Sub("data")).ok());
    dataset_ = new Dataset(LoadDataset(scratch_->Sub("data")).value());
    cache_ = new OperatorCache();
    const ModelTrainingSpec spec = ResolveTraining(MatcherRequest(40), *dataset_).value();
    trained_ = new TrainedModel(TrainModel(*dataset_, spec, *cache_).value());
  }
  static void TearDownTestSuite() {
    delete trained_;
    delete cache_;
    delete dataset_;
    delete scratch_;
  }

  // Mean distance (in the area-normalised frame of the source) between the matched and the true source vertex of
  // every ground-truth pair, over every ordered pair of shapes of a category (train and test shapes).
  static double MeanGroundTruthError(const LearnedMatcher& matcher, const LearnedMatchOptions& options) {
    std::vector<TriMesh> meshes;
    std::vector<std::shared_ptr<const MeshOperators>> ops;
    for (int s = 0; s < static_cast<int>(dataset_->shapes.size()); ++s) {
      TriMesh mesh = LoadShapeMesh(*dataset_, s).value();
      EXPECT_TRUE(NormalizeArea(mesh).ok());
      ops.push_back(cache_->GetOrCompute(mesh, matcher.OperatorOptions(options)).value());
      meshes.push_back(std::move(mesh));
    }
    double sum = 0;
    int count = 0;
    for (int a = 0; a < static_cast<int>(meshes.size()); ++a) {
      for (int b = 0; b < static_cast<int>(meshes.size()); ++b) {
        if (a == b || dataset_->shapes[a].category != dataset_->shapes[b].category) continue;
        const LearnedMatch m = matcher.Match(meshes[a], *ops[a], meshes[b], *ops[b], options).value();
        const CorrespondingVertices truth = GroundTruthPairs(*dataset_, a, b, meshes[a], meshes[b]).value();
        for (size_t k = 0; k < truth.target_vertices.size(); ++k) {
          const int predicted = m.target_to_source[truth.target_vertices[k]];
          sum += (meshes[a].V.row(predicted) - meshes[a].V.row(truth.source_vertices[k])).norm();
          ++count;
        }
      }
    }
    return sum / count;
  }

  static testing::ScratchDir* scratch_;
  static Dataset* dataset_;
  static OperatorCache* cache_;
  static TrainedModel* trained_;
};
testing::ScratchDir* MatcherKindTest::scratch_ = nullptr;
Dataset* MatcherKindTest::dataset_ = nullptr;
OperatorCache* MatcherKindTest::cache_ = nullptr;
TrainedModel* MatcherKindTest::trained_ = nullptr;

TEST_F(MatcherKindTest, TrainingWithoutLabelsLowersTheLossAndBeatsTheUntrainedNetwork) {
  ASSERT_NE(trained_->matcher, nullptr);
  EXPECT_FALSE(trained_->basis.has_value());
  const std::vector<double>& losses = trained_->training.epoch_losses;
  ASSERT_EQ(losses.size(), 40u);
  EXPECT_LT(losses.back(), 0.7 * losses.front()) << losses.front() << " -> " << losses.back();

  // Same seed, so the same initial weights as the training started from.
  const std::shared_ptr<LearnedMatcher> untrained = LearnedMatcher::Create(TinyMatcher()).value();
  LearnedMatchOptions raw;
  raw.zoomout_k_end = 0;  // the learned functional map's own point maps
  const double before = MeanGroundTruthError(*untrained, raw);
  const double after = MeanGroundTruthError(*trained_->matcher, raw);
  EXPECT_LT(after, 0.7 * before) << "untrained " << before << ", trained " << after;
  // Refinement keeps the advantage.
  LearnedMatchOptions refined;
  refined.zoomout_k_end = 60;
  refined.zoomout_samples = 200;
  const double refined_before = MeanGroundTruthError(*untrained, refined);
  const double refined_after = MeanGroundTruthError(*trained_->matcher, refined);
  EXPECT_LT(refined_after, 0.7 * refined_before) << "untrained " << refined_before << ", trained " << refined_after;
}

TEST_F(MatcherKindTest, AStoppedTrainingResumesFromItsCheckpoint) {
  const std::string dir = scratch_->Sub("checkpoints");
  const TrainedModel first = TrainModel(*dataset_, ResolveTraining(MatcherRequest(2, dir), *dataset_).value(), *cache_).value();
  EXPECT_EQ(first.training.epochs_run, 2);
  TrainingRequest more = MatcherRequest(4, dir);
  more.matcher_training.resume = true;
  const TrainedModel resumed = TrainModel(*dataset_, ResolveTraining(more, *dataset_).value(), *cache_).value();
  EXPECT_EQ(resumed.training.resumed_from_epoch, 2);
  EXPECT_EQ(resumed.training.epochs_run, 2);
  // The same four epochs in one run give the same weights (the epochs' randomness derives from seed and epoch).
  const TrainedModel straight =
      TrainModel(*dataset_, ResolveTraining(MatcherRequest(4), *dataset_).value(), *cache_).value();
  EXPECT_EQ(resumed.matcher->SerializeWeights().size(), straight.matcher->SerializeWeights().size());
  const std::vector<torch::Tensor> a = LearnedMatcherAccess::Network(*resumed.matcher)->parameters();
  const std::vector<torch::Tensor> b = LearnedMatcherAccess::Network(*straight.matcher)->parameters();
  for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(torch::allclose(a[i], b[i], 1e-4, 1e-5)) << i;
}

// Data-parallel training of the matcher kind through the pipeline (docs/design.md section 14): two ranks of one
// group per step, their operators split between them over one cache directory, follow one process of two groups
// per step; the ranks end bit-identical, and the group computes each shape's operators once.
TEST_F(MatcherKindTest, TwoRanksOfOneGroupPerStepFollowOneProcessOfTwo) {
  constexpr int kEpochs = 3;
  TrainingRequest request = MatcherRequest(kEpochs);
  request.matcher_training.groups_per_step = 2;
  const TrainedModel single =
      TrainModel(*dataset_, ResolveTraining(request, *dataset_).value(), *cache_).value();
  request.matcher_training.groups_per_step = 1;
  const ModelTrainingSpec spec = ResolveTraining(request, *dataset_).value();

  std::vector<absl::StatusOr<TrainedModel>> ranks(2, absl::UnknownError("not run"));
  std::vector<OperatorCacheStats> stats(2);
  const std::string cache_dir = scratch_->Sub("data-parallel-operators");
  const std::vector<absl::Status> results = testing::RunOnRanks(
      2,
      [&](const std::shared_ptr<distributed::DataParallelGroup>& group) {
        OperatorCacheOptions cache_options;
        cache_options.disk_directory = cache_dir;
        OperatorCache cache(cache_options);
        ModelTrainingSpec per_rank = spec;
        per_rank.parallel = group;
        ranks[group->rank()] = TrainModel(*dataset_, per_rank, cache);
        stats[group->rank()] = cache.stats();
        return ranks[group->rank()].status();
      },
      /*timeout=*/60);
  for (int r = 0; r < 2; ++r) ASSERT_TRUE(results[r].ok()) << "rank " << r << ": " << results[r];
  const int train_shapes = static_cast<int>(dataset_->Split(spec.split).value()->train.size());
  EXPECT_EQ(stats[0].misses + stats[1].misses, train_shapes) << "operators computed more than once in the group";
  EXPECT_GT(stats[1].misses, 0);

  const nlohmann::json training = nlohmann::json::parse(ranks[0]->manifest.training_json);
  EXPECT_EQ(training.at("world_size"), 2);
  EXPECT_EQ(training.at("groups_per_step"), 2);
  ASSERT_EQ(ranks[0]->training.epoch_losses.size(), single.training.epoch_losses.size());
  for (size_t e = 0; e < single.training.epoch_losses.size(); ++e) {
    EXPECT_NEAR(ranks[0]->training.epoch_losses[e], single.training.epoch_losses[e],
                1e-4 * std::abs(single.training.epoch_losses[e]));
  }
  const std::vector<torch::Tensor> expected = LearnedMatcherAccess::Network(*single.matcher)->parameters();
  const std::vector<torch::Tensor> p0 = LearnedMatcherAccess::Network(*ranks[0]->matcher)->parameters();
  const std::vector<torch::Tensor> p1 = LearnedMatcherAccess::Network(*ranks[1]->matcher)->parameters();
  ASSERT_EQ(p0.size(), expected.size());
  double between = 0, worst = 0, scale = 0;
  for (size_t i = 0; i < expected.size(); ++i) {
    between = std::max(between, (p0[i] - p1[i]).abs().max().item<double>());
    worst = std::max(worst, (p0[i] - expected[i]).abs().max().item<double>());
    scale = std::max(scale, expected[i].abs().max().item<double>());
  }
  EXPECT_EQ(between, 0) << "the ranks' weights differ";
  EXPECT_LT(worst, 1e-4 * scale) << "largest difference from one process " << worst << " (scale " << scale << ")";
  // ... and two groups per step is not one: a process of one group per step ends elsewhere.
  const TrainedModel one_group = TrainModel(*dataset_, spec, *cache_).value();
  double moved = 0;
  const std::vector<torch::Tensor> q = LearnedMatcherAccess::Network(*one_group.matcher)->parameters();
  for (size_t i = 0; i < expected.size(); ++i) moved = std::max(moved, (q[i] - expected[i]).abs().max().item<double>());
  EXPECT_GT(moved, 1e-3 * scale);
}

// The authors' input, xyz, as an option: trained with rotation augmentation, stored and loaded with that input.
TEST_F(MatcherKindTest, AnXyzInputMatcherTrainsWithRotationAugmentation) {
  TrainingRequest r = MatcherRequest(60);
  r.matcher.input = MatcherInput::kXyz;
  r.matcher_training.augment_rotation_axis = 1;
  const TrainedModel xyz = TrainModel(*dataset_, ResolveTraining(r, *dataset_).value(), *cache_).value();
  const std::vector<double>& losses = xyz.training.epoch_losses;
  ASSERT_EQ(losses.size(), 60u);
  // Single epochs are noisy (every step turns the shapes anew, and an unlucky turn spikes the loss by up to 5x):
  // compare the medians of the first and the last fifteen epochs.
  const auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  const double first = median({losses.begin(), losses.begin() + 15});
  const double last = median({losses.end() - 15, losses.end()});
  EXPECT_LT(last, 0.9 * first) << first << " -> " << last << " (" << absl::StrJoin(losses, " ") << ")";
  EXPECT_EQ(nlohmann::json::parse(xyz.manifest.config_json).at("input"), "xyz");
  EXPECT_EQ(nlohmann::json::parse(xyz.manifest.training_json).at("options").at("augment_rotation_axis"), 1);
  const std::shared_ptr<LearnedMatcher> loaded =
      LearnedMatcher::Load(xyz.matcher->ConfigJson(), xyz.matcher->SerializeWeights()).value();
  EXPECT_EQ(loaded->config().input, MatcherInput::kXyz);
  TriMesh a = LoadShapeMesh(*dataset_, 0).value(), b = LoadShapeMesh(*dataset_, 1).value();
  ASSERT_TRUE(NormalizeArea(a).ok());
  ASSERT_TRUE(NormalizeArea(b).ok());
  const auto ops_a = cache_->GetOrCompute(a, loaded->OperatorOptions()).value();
  const auto ops_b = cache_->GetOrCompute(b, loaded->OperatorOptions()).value();
  EXPECT_EQ(loaded->Match(a, *ops_a, b, *ops_b).value().target_to_source.size(), static_cast<size_t>(b.num_vertices()));
  TrainingRequest bad = MatcherRequest(1);
  bad.matcher_training.augment_rotation_axis = 3;
  EXPECT_EQ(ResolveTraining(bad, *dataset_).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(MatcherKindTest, RequestsThatDoNotApplyToTheMatcherAreRefused) {
  TrainingRequest with_k1 = MatcherRequest(1);
  with_k1.k1 = 30;
  EXPECT_EQ(ResolveTraining(with_k1, *dataset_).status().code(), absl::StatusCode::kInvalidArgument);
  TrainingRequest with_maps = MatcherRequest(1);
  with_maps.maps = PointMapSource::kAxiomatic;
  EXPECT_EQ(ResolveTraining(with_maps, *dataset_).status().code(), absl::StatusCode::kInvalidArgument);
  TrainingRequest to_linear = MatcherRequest(1);
  to_linear.kind = ModelKind::kLinear;
  const absl::Status s = ResolveTraining(to_linear, *dataset_).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("matcher options"), std::string::npos) << s;
  TrainingRequest bad = MatcherRequest(1);
  bad.matcher_training.shapes_per_step = 1;
  EXPECT_NE(ResolveTraining(bad, *dataset_).status().message().find("shapes_per_step"), std::string::npos);
}

TEST_F(MatcherKindTest, AStoredMatcherHasNoBasisLoadsBackAndServesLearnedMatches) {
  std::unique_ptr<ModelStore> store = CheckedStore(scratch_->Sub("store"));
  ModelManifest manifest = trained_->manifest;
  manifest.name = "tiny-matcher";
  const std::shared_ptr<const StoredModel> stored =
      store->Publish(manifest, trained_->basis_or_null(), trained_->write_files).value();
  EXPECT_EQ(stored->basis, nullptr);
  EXPECT_EQ(stored->manifest.kind, "matcher");
  EXPECT_EQ(StoredModelKind(stored->manifest).value(), ModelKind::kMatcher);
  const std::shared_ptr<const LearnedMatcher> loaded = LoadMatcherKind(*stored).value();
  EXPECT_EQ(loaded->SerializeWeights(), trained_->matcher->SerializeWeights());

  OperatorCache cache;
  LatentService service(store.get(), &cache);
  const TriMesh source = LoadShapeMesh(*dataset_, 0).value();
  const TriMesh target = LoadShapeMesh(*dataset_, 1).value();
  const MatchResult learned = service.Match(source, target, "tiny-matcher", 0, nullptr).value();
  EXPECT_EQ(learned.method, "learned");
  EXPECT_EQ(static_cast<int64_t>(learned.target_to_source.size()), target.num_vertices());
  EXPECT_GE(learned.quality.orthogonality_error, 0);
  EXPECT_EQ(service.Match(source, target, "tiny-matcher", 0, nullptr, MatchMethod::kAxiomatic).value().method,
            "axiomatic");
  EXPECT_EQ(service.Match(source, target, "", 0, nullptr, MatchMethod::kLearned).status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(service.Match(source, target, "no-such-matcher", 0, nullptr).status().code(), absl::StatusCode::kNotFound);
  // A matcher serves no codes, and says so.
  const absl::Status encode = service.Encode("tiny-matcher", 0, source, "", nullptr).status();
  EXPECT_EQ(encode.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(encode.message().find("matcher"), std::string::npos) << encode;
  // A mesh the matcher cannot take (fewer vertices than its eigenbasis) is refused by name; the service goes on.
  const absl::Status small = service.Match(MakeIcosphere(1), target, "tiny-matcher", 0, nullptr).status();
  EXPECT_EQ(small.code(), absl::StatusCode::kInvalidArgument) << small;
  EXPECT_NE(small.message().find("source mesh"), std::string::npos) << small;
  EXPECT_TRUE(service.Match(source, target, "tiny-matcher", 0, nullptr).ok());
  EXPECT_EQ(ParseMatchMethod("telepathy").status().code(), absl::StatusCode::kInvalidArgument);
}

// The unsupervised path of the other kinds: a linear model whose map network comes from the matcher (no label read
// within a category) carries the matcher, and Encode matches new inputs to its templates with it.
TEST_F(MatcherKindTest, AModelTrainedOnLearnedMapsCarriesItsMatcherAndEncodesWithIt) {
  TrainingRequest r;
  r.kind = ModelKind::kLinear;
  r.dataset_label = "synthetic";
  r.k1 = 16;
  r.k2 = 12;
  r.maps = PointMapSource::kLearned;
  // No matcher given: the pipeline would train one first (tests/core/service/unsupervised_pipeline_test.cc).
  EXPECT_TRUE(ResolveTraining(r, *dataset_).value().train_matcher);
  r.build.matcher = trained_->matcher;
  EXPECT_FALSE(ResolveTraining(r, *dataset_).value().train_matcher);
  const TrainedModel linear = TrainModel(*dataset_, ResolveTraining(r, *dataset_).value(), *cache_).value();
  const nlohmann::json config = nlohmann::json::parse(linear.manifest.config_json);
  EXPECT_EQ(config.at("maps"), "learned");
  EXPECT_TRUE(config.at("matcher").is_object());
  const nlohmann::json training = nlohmann::json::parse(linear.manifest.training_json);
  EXPECT_GT(training.at("learned_edges").get<int>(), 0);

  std::unique_ptr<ModelStore> store = CheckedStore(scratch_->Sub("store-learned"));
  ModelManifest manifest = linear.manifest;
  manifest.name = "linear-on-learned";
  ASSERT_TRUE(store->Publish(manifest, linear.basis_or_null(), linear.write_files).ok());
  OperatorCache cache;
  LatentService service(store.get(), &cache);
  const LatentService::ServedModel served = service.Resolve("linear-on-learned", 0).value();
  ASSERT_NE(served.matcher, nullptr);
  EXPECT_EQ(served.matcher->SerializeWeights(), trained_->matcher->SerializeWeights());
  ASSERT_NE(served.learned_template_sides, nullptr);
  EXPECT_EQ(served.learned_template_sides->size(), served.stored->basis->templates.size());
  const int test_shape = dataset_->splits.front().test.front();
  const EncodeResult encoded =
      service.Encode("linear-on-learned", 0, LoadShapeMesh(*dataset_, test_shape).value(), "", nullptr).value();
  EXPECT_EQ(encoded.template_category, dataset_->shapes[test_shape].category);
  EXPECT_EQ(encoded.match_quality.orientation_residual, 0);  // the learned score has no orientation term
  EXPECT_EQ(service.Match(LoadShapeMesh(*dataset_, 0).value(), LoadShapeMesh(*dataset_, 1).value(),
                          "linear-on-learned", 0, nullptr)
                .value()
                .method,
            "learned");
}

// An autoencoder on learned maps (no label read anywhere): its examples are mapped by the matcher too, it trains,
// carries the matcher and encodes.
TEST_F(MatcherKindTest, AnAutoencoderTrainsOnLearnedMapsEndToEnd) {
  TrainingRequest r;
  r.kind = ModelKind::kAutoencoder;
  r.dataset_label = "synthetic";
  r.k1 = 16;
  r.k2 = 12;
  r.maps = PointMapSource::kLearned;
  r.build.matcher = trained_->matcher;
  r.network.width = 8;
  r.network.blocks = 1;
  r.latent_features = 4;
  r.training.epochs = 2;
  const ModelTrainingSpec spec = ResolveTraining(r, *dataset_).value();
  EXPECT_EQ(spec.training.distance_loss_weight, 10);  // not ground truth: the distance loss is on
  const TrainedModel ae = TrainModel(*dataset_, spec, *cache_).value();
  ASSERT_EQ(ae.training.epoch_losses.size(), 2u);
  EXPECT_TRUE(std::isfinite(ae.training.epoch_losses.back()));
  EXPECT_TRUE(nlohmann::json::parse(ae.manifest.config_json).at("matcher").is_object());
  std::unique_ptr<ModelStore> store = CheckedStore(scratch_->Sub("store-ae-learned"));
  ModelManifest manifest = ae.manifest;
  manifest.name = "ae-on-learned";
  ASSERT_TRUE(store->Publish(manifest, ae.basis_or_null(), ae.write_files).ok());
  OperatorCache cache;
  LatentService service(store.get(), &cache);
  const int test_shape = dataset_->splits.front().test.front();
  const EncodeResult encoded =
      service.Encode("ae-on-learned", 0, LoadShapeMesh(*dataset_, test_shape).value(), "", nullptr).value();
  EXPECT_EQ(encoded.code.values.rows(), 12);
  EXPECT_TRUE(encoded.code.values.allFinite());
}

TEST_F(MatcherKindTest, AMatcherWithDamagedWeightsOrConfigIsRefusedAtLoad) {
  const std::shared_ptr<LearnedMatcher> m = LearnedMatcher::Create(TinyMatcher()).value();
  std::string weights = m->SerializeWeights();
  EXPECT_TRUE(LearnedMatcher::Load(m->ConfigJson(), weights).ok());
  EXPECT_FALSE(LearnedMatcher::Load(m->ConfigJson(), weights.substr(0, weights.size() / 2)).ok());
  EXPECT_EQ(LearnedMatcher::Load("{\"k\": -3}", weights).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(LearnedMatcher::Load("{\"input\": \"normals\"}", weights).status().code(), absl::StatusCode::kInvalidArgument);
  // The xyz network has 3 input channels: WKS weights do not fit it.
  EXPECT_FALSE(LearnedMatcher::Load("{\"input\": \"xyz\", \"k\": 20, \"wks_energies\": 32, \"width\": 32, "
                                    "\"blocks\": 2, \"features\": 32}",
                                    weights)
                   .ok());
  EXPECT_EQ(LearnedMatcher::Load("[1, 2]", weights).status().code(), absl::StatusCode::kInvalidArgument);
  // Another width: the weights do not fit, named as such.
  MatcherConfig wider = TinyMatcher();
  wider.width = 48;
  const std::shared_ptr<LearnedMatcher> w = LearnedMatcher::Create(wider).value();
  EXPECT_FALSE(LearnedMatcher::Load(w->ConfigJson(), weights).ok());
}

}  // namespace
}  // namespace meshae
