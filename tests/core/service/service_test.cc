// LatentService and TrainingJobs end to end on a small synthetic collection: train a linear model as a job,
// then encode, decode, combine and match through the service, and the service's refusals; and a tiny
// autoencoder (spectral and global pooling) trained as a job and served by the same LatentService.
#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <numeric>
#include <string>

#include <nlohmann/json.hpp>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/common/file_util.h"
#include "core/data/dataset.h"
#include "core/data/synthetic_collection.h"
#include "core/mesh/normalization.h"
#include "core/mesh/primitives.h"
#include "core/model/autoencoder_model.h"
#include "core/nn/matmul_precision.h"
#include "core/service/codec_loader.h"
#include "core/service/latent_service.h"
#include "core/service/model_kinds.h"
#include "core/service/model_trainer.h"
#include "core/service/training_jobs.h"
#include "core/service/training_request.h"
#include "tests/testing/scratch_dir.h"
#include "tests/testing/small_collection.h"

namespace meshae {
namespace {


TrainJobRequest SmallSpec(const std::string& name, const std::string& dataset_dir) {
  TrainJobRequest spec;
  spec.model_name = name;
  spec.dataset_dir = dataset_dir;
  spec.training.dataset_label = "synthetic";
  spec.training.k1 = 12;
  spec.training.k2 = 10;
  return spec;
}

OperationStatus WaitDone(TrainingJobs& jobs, const std::string& id) {
  OperationStatus status = jobs.Get(id).value();
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::minutes(3);
  while (!status.done() && std::chrono::steady_clock::now() < give_up) {
    status = jobs.WaitForChange(id, status.revision, std::chrono::milliseconds(500)).value();
  }
  return status;
}

// One trained model shared by the tests (training takes a few seconds).
class ServiceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    data_scratch_ = new testing::ScratchDir("service_test_data");
    store_scratch_ = new testing::ScratchDir("service_test_store");
    data_dir_ = new std::string(data_scratch_->Sub("synthetic"));
    store_dir_ = new std::string(store_scratch_->Sub("store"));
    SyntheticCollectionOptions options;
    options.shapes_per_category = 4;
    options.min_vertices = 400;
    options.max_vertices = 600;
    options.num_landmarks = 200;
    WriteSyntheticCollection(GenerateSyntheticCollection(options).value(), *data_dir_).IgnoreError();
    store_ = ModelStore::Open(*store_dir_).value().release();
    cache_ = new OperatorCache();
    jobs_ = new TrainingJobs(store_, cache_);
    const OperationStatus started = jobs_->Start(SmallSpec("shapes", *data_dir_)).value();
    trained_ = new OperationStatus(WaitDone(*jobs_, started.id));
    service_ = new LatentService(store_, cache_);
  }
  static void TearDownTestSuite() {
    delete service_;
    delete jobs_;
    delete cache_;
    delete store_;
    delete trained_;
    delete data_dir_;
    delete store_dir_;
    delete data_scratch_;
    delete store_scratch_;
  }

  // A test shape of the dataset (file coordinates) and its category.
  static std::pair<TriMesh, std::string> TestShape() {
    const Dataset dataset = LoadDataset(*data_dir_).value();
    const int s = dataset.splits.front().test.front();
    return {LoadShapeMesh(dataset, s).value(), dataset.shapes[s].category};
  }

  static testing::ScratchDir* data_scratch_;
  static testing::ScratchDir* store_scratch_;
  static std::string* data_dir_;
  static std::string* store_dir_;
  static ModelStore* store_;
  static OperatorCache* cache_;
  static TrainingJobs* jobs_;
  static OperationStatus* trained_;
  static LatentService* service_;
};
testing::ScratchDir* ServiceTest::data_scratch_ = nullptr;
testing::ScratchDir* ServiceTest::store_scratch_ = nullptr;
std::string* ServiceTest::data_dir_ = nullptr;
std::string* ServiceTest::store_dir_ = nullptr;
ModelStore* ServiceTest::store_ = nullptr;
OperatorCache* ServiceTest::cache_ = nullptr;
TrainingJobs* ServiceTest::jobs_ = nullptr;
OperationStatus* ServiceTest::trained_ = nullptr;
LatentService* ServiceTest::service_ = nullptr;

TEST_F(ServiceTest, TrainingJobPublishesAVersion) {
  ASSERT_EQ(trained_->state, OperationState::kSucceeded) << trained_->error;
  EXPECT_EQ(trained_->result_version, 1);
  EXPECT_TRUE(trained_->done());
  const auto model = store_->Get("shapes").value();
  EXPECT_EQ(model->manifest.kind, "linear");
  EXPECT_EQ(model->basis->config.k2, 10);
  EXPECT_EQ(model->basis->templates.size(), 3u);
}

// A category's template encoded and decoded comes back as itself up to the latent band: it matches itself by
// the identity, so the round trip is the projection onto the template's latent span, in the caller's frame.
TEST_F(ServiceTest, TemplateRoundTripIsCloseToTheInput) {
  ASSERT_EQ(trained_->state, OperationState::kSucceeded);
  const Dataset dataset = LoadDataset(*data_dir_).value();
  const DatasetCategory& category = dataset.categories.front();
  const TriMesh mesh = LoadShapeMesh(dataset, category.template_shape).value();
  const EncodeResult encoded = service_->Encode("shapes", 0, mesh, category.name, nullptr).value();
  EXPECT_EQ(encoded.code.model, "shapes");
  EXPECT_EQ(encoded.code.model_version, 1);
  EXPECT_EQ(encoded.code.values.rows(), 10);
  EXPECT_EQ(encoded.code.values.cols(), 3);
  EXPECT_EQ(encoded.template_category, category.name);
  EXPECT_EQ(encoded.vertices, mesh.num_vertices());
  const DecodeResult decoded = service_->Decode(encoded.code, category.name, encoded.normalization, nullptr).value();
  ASSERT_EQ(decoded.mesh.num_vertices(), mesh.num_vertices());
  EXPECT_TRUE((decoded.mesh.F.array() == mesh.F.array()).all());
  const double size = std::sqrt(SurfaceArea(mesh));
  const double rms = std::sqrt((decoded.mesh.V - mesh.V).rowwise().squaredNorm().mean());
  EXPECT_LT(rms, 0.1 * size);
  // The latent span holds the constant function, so the mass-weighted mean (the template's lumped mass) is kept
  // exactly: in the caller's frame, and at the origin of the normalised frame without de-normalisation.
  const auto model = store_->Get("shapes").value();
  const Eigen::VectorXd& mass = model->basis->templates[encoded.template_index].operators.mass;
  auto weighted_mean = [&](const VertexMatrix& V) {
    return Eigen::RowVector3d((mass.transpose() * V) / mass.sum());
  };
  EXPECT_LT((weighted_mean(decoded.mesh.V) - weighted_mean(mesh.V)).norm(), 1e-6 * size);
  const DecodeResult raw = service_->Decode(encoded.code, category.name, std::nullopt, nullptr).value();
  EXPECT_LT(weighted_mean(raw.mesh.V).norm(), 1e-6);
}

TEST_F(ServiceTest, EncodingAgainHitsTheCacheAndGivesTheSameCode) {
  ASSERT_EQ(trained_->state, OperationState::kSucceeded);
  const auto [mesh, category] = TestShape();
  const EncodeResult first = service_->Encode("shapes", 0, mesh, category, nullptr).value();
  EXPECT_EQ(first.template_category, category);
  const EncodeResult again = service_->Encode("shapes", 0, mesh, category, nullptr).value();
  EXPECT_TRUE(again.seconds.operators_cached);
  EXPECT_TRUE(again.code.values.isApprox(first.code.values, 1e-12));
  const DecodeResult decoded = service_->Decode(first.code, category, first.normalization, nullptr).value();
  EXPECT_TRUE(decoded.mesh.V.allFinite());
}

TEST_F(ServiceTest, EncodeWithoutCategoryPicksATemplate) {
  ASSERT_EQ(trained_->state, OperationState::kSucceeded);
  const auto [mesh, category] = TestShape();
  const EncodeResult encoded = service_->Encode("shapes", 0, mesh, "", nullptr).value();
  EXPECT_FALSE(encoded.template_category.empty());
  EXPECT_GE(encoded.match_quality.selection_score(), 0);
}

TEST_F(ServiceTest, CombineAndItsRefusals) {
  ASSERT_EQ(trained_->state, OperationState::kSucceeded);
  const auto [mesh, category] = TestShape();
  const LatentCode a = service_->Encode("shapes", 0, mesh, category, nullptr).value().code;
  LatentCode b = a;
  b.values *= 3.0;
  const LatentCode mid = service_->Combine({a, b}, {0.5, 0.5}).value();
  EXPECT_TRUE(mid.values.isApprox(2.0 * a.values, 1e-12));
  EXPECT_EQ(service_->Combine({}, {}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(service_->Combine({a, b}, {1.0}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(service_->Combine({a}, {std::nan("")}).status().code(), absl::StatusCode::kInvalidArgument);
  LatentCode other = a;
  other.model = "elsewhere";
  EXPECT_EQ(service_->Combine({a, other}, {1, 1}).status().code(), absl::StatusCode::kFailedPrecondition);
  LatentCode small = a;
  small.values.resize(2, 3);
  EXPECT_EQ(service_->Combine({a, small}, {1, 1}).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(ServiceTest, DecodeRefusesForeignAndMalformedCodes) {
  ASSERT_EQ(trained_->state, OperationState::kSucceeded);
  LatentCode code{"shapes", 1, Eigen::MatrixXd::Zero(10, 3)};
  EXPECT_TRUE(service_->Decode(code, "", std::nullopt, nullptr).ok());
  LatentCode unknown = code;
  unknown.model = "nope";
  EXPECT_EQ(service_->Decode(unknown, "", std::nullopt, nullptr).status().code(), absl::StatusCode::kNotFound);
  LatentCode later = code;
  later.model_version = 99;
  EXPECT_EQ(service_->Decode(later, "", std::nullopt, nullptr).status().code(), absl::StatusCode::kNotFound);
  LatentCode unversioned = code;
  unversioned.model_version = 0;
  EXPECT_EQ(service_->Decode(unversioned, "", std::nullopt, nullptr).status().code(),
            absl::StatusCode::kInvalidArgument);
  LatentCode wrong = code;
  wrong.values.resize(9, 3);
  EXPECT_EQ(service_->Decode(wrong, "", std::nullopt, nullptr).status().code(), absl::StatusCode::kInvalidArgument);
  LatentCode nan = code;
  nan.values(0, 0) = std::nan("");
  EXPECT_EQ(service_->Decode(nan, "", std::nullopt, nullptr).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(service_->Decode(code, "dragons", std::nullopt, nullptr).status().code(), absl::StatusCode::kNotFound);
  SimilarityTransform bad;
  bad.scale = 0;
  EXPECT_EQ(service_->Decode(code, "", bad, nullptr).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(ServiceTest, EncodeRefusals) {
  ASSERT_EQ(trained_->state, OperationState::kSucceeded);
  const auto [mesh, category] = TestShape();
  EXPECT_EQ(service_->Encode("nope", 0, mesh, "", nullptr).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(service_->Encode("", 0, mesh, "", nullptr).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(service_->Encode("shapes", 7, mesh, "", nullptr).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(service_->Encode("shapes", 0, mesh, "dragons", nullptr).status().code(), absl::StatusCode::kNotFound);
  // Too few vertices for the matching's eigenbasis.
  EXPECT_EQ(service_->Encode("shapes", 0, MakeIcosphere(1), "", nullptr).status().code(),
            absl::StatusCode::kInvalidArgument);
  TriMesh broken = mesh;
  broken.F(0, 0) = static_cast<int>(broken.num_vertices()) + 5;
  EXPECT_EQ(service_->Encode("shapes", 0, broken, "", nullptr).status().code(), absl::StatusCode::kInvalidArgument);
  // A cancelled call stops with the check's status.
  const CancelCheck cancelled = [] { return absl::CancelledError("client went away"); };
  EXPECT_EQ(service_->Encode("shapes", 0, mesh, "", cancelled).status().code(), absl::StatusCode::kCancelled);
  const CancelCheck late = [] { return absl::DeadlineExceededError("deadline passed"); };
  EXPECT_EQ(service_->Match(mesh, mesh, "", 0, late).status().code(), absl::StatusCode::kDeadlineExceeded);
}

// A deadline reaches into the work: the check is consulted within the eigensolve and the matching (many times,
// not only between stages), and a refusal there ends the Encode with its status.
TEST_F(ServiceTest, CancellationReachesIntoTheOperatorsAndTheMatching) {
  TriMesh mesh = MakeIcosphere(4, 1.1);  // never encoded before: its operators are computed here
  int calls = 0;
  const CancelCheck counting = [&calls] {
    ++calls;
    return absl::OkStatus();
  };
  ASSERT_TRUE(service_->Encode("shapes", 0, mesh, "", counting).ok());
  EXPECT_GT(calls, 20);

  mesh.V.col(0) *= 1.2;  // another shape (a uniform scale would normalise away): its operators are computed again
  int refused_after = 0;
  const CancelCheck deadline = [&refused_after] {
    return ++refused_after > 12 ? absl::DeadlineExceededError("deadline exceeded") : absl::OkStatus();
  };
  const absl::Status stopped = service_->Encode("shapes", 0, mesh, "", deadline).status();
  EXPECT_TRUE(absl::IsDeadlineExceeded(stopped)) << stopped;
  EXPECT_EQ(refused_after, 13);
  // The cancelled computation left nothing behind: the same mesh encodes normally afterwards.
  EXPECT_TRUE(service_->Encode("shapes", 0, mesh, "", nullptr).ok());
}

TEST_F(ServiceTest, MatchOfAMeshToItselfIsTheIdentity) {
  const auto [mesh, category] = TestShape();
  const MatchResult m = service_->Match(mesh, mesh, "", 0, nullptr).value();
  ASSERT_EQ(m.target_to_source.size(), static_cast<size_t>(mesh.num_vertices()));
  int fixed = 0;
  for (size_t v = 0; v < m.target_to_source.size(); ++v) fixed += m.target_to_source[v] == static_cast<int>(v);
  EXPECT_EQ(fixed, static_cast<int>(mesh.num_vertices()));
  EXPECT_EQ(m.method, "axiomatic");
  EXPECT_EQ(service_->Match(mesh, mesh, "nope", 0, nullptr).status().code(), absl::StatusCode::kNotFound);
}

TEST_F(ServiceTest, AVersionDirectoryFilledAgainIsServedByItsNewContent) {
  const OperationStatus first = WaitDone(*jobs_, jobs_->Start(SmallSpec("refilled", *data_dir_)).value().id);
  ASSERT_EQ(first.state, OperationState::kSucceeded) << first.error;
  const auto [mesh, category] = TestShape();
  ASSERT_EQ(service_->Encode("refilled", 0, mesh, "", nullptr).value().code.values.rows(), 10);  // now cached

  // The version is removed by hand and a model with another basis (k2 8) copied in under the same number, as the
  // README's "copy a lab model into STORE/<name>/<version>/" allows.
  const std::string version_dir = *store_dir_ + "/refilled/1";
  ASSERT_TRUE(RemoveDirectoryRecursively(version_dir).ok());
  ASSERT_TRUE(store_->Rescan().ok());
  ASSERT_TRUE(store_->Versions("refilled").empty());
  const Dataset dataset = LoadDataset(*data_dir_).value();
  TrainingRequest other;
  other.k1 = 12;
  other.k2 = 8;
  TrainedModel trained = TrainModel(dataset, ResolveTraining(other, dataset).value(), *cache_).value();
  trained.manifest.name = "refilled";
  trained.manifest.version = 1;
  ASSERT_TRUE(WriteModelDirectory(version_dir, trained.manifest, trained.basis_or_null(), trained.write_files).ok());
  ASSERT_TRUE(store_->Rescan().ok());

  // Served by what is on disk now, not by the codec cached for the removed content.
  const EncodeResult encoded = service_->Encode("refilled", 0, mesh, "", nullptr).value();
  EXPECT_EQ(encoded.code.values.rows(), 8);
  EXPECT_EQ(encoded.code.model_version, 1);
  EXPECT_TRUE(service_->Decode(encoded.code, "", std::nullopt, nullptr).ok());
}

TEST_F(ServiceTest, JobRefusalsAndCancellation) {
  TrainJobRequest bad = SmallSpec("bad/name", *data_dir_);
  EXPECT_EQ(jobs_->Start(bad).status().code(), absl::StatusCode::kInvalidArgument);
  TrainJobRequest detail = SmallSpec("ok", *data_dir_);
  detail.training.detail = "blurry";
  EXPECT_EQ(jobs_->Start(detail).status().code(), absl::StatusCode::kInvalidArgument);
  TrainJobRequest sizes = SmallSpec("ok", *data_dir_);
  sizes.training.k2 = 20;
  EXPECT_EQ(jobs_->Start(sizes).status().code(), absl::StatusCode::kInvalidArgument);
  TrainJobRequest split = SmallSpec("ok", *data_dir_);
  split.training.split = "nosplit";
  EXPECT_EQ(jobs_->Start(split).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(jobs_->Get("op-none").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(jobs_->Cancel("op-none").status().code(), absl::StatusCode::kNotFound);

  // A job on a missing dataset is refused before it is queued, naming the directory; nothing is published.
  const std::vector<int64_t> before = store_->Versions("missing");
  const absl::Status missing = jobs_->Start(SmallSpec("missing", *data_dir_ + "-nowhere")).status();
  EXPECT_EQ(missing.code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.message().find("-nowhere"), std::string::npos) << missing;
  EXPECT_EQ(store_->Versions("missing"), before);
  EXPECT_TRUE(store_->Versions("ok").empty());

  // Cancelled right away (pending or at its first step): ends cancelled, nothing published.
  const OperationStatus started = jobs_->Start(SmallSpec("cancelled", *data_dir_)).value();
  jobs_->Cancel(started.id).IgnoreError();
  const OperationStatus cancelled = WaitDone(*jobs_, started.id);
  EXPECT_EQ(cancelled.state, OperationState::kCancelled);
  EXPECT_TRUE(store_->Versions("cancelled").empty());
}

// ------------------------------------------------------------------------------------------------ Autoencoder

// A tiny autoencoder: one category of a few small shapes, a narrow one-block network, two epochs.
class AutoencoderJobsTest : public ::testing::Test {
 protected:
  static constexpr int kK2 = 6;
  static constexpr int kFeatures = 4;

  static void SetUpTestSuite() {
    data_scratch_ = new testing::ScratchDir("service_ae_data");
    store_scratch_ = new testing::ScratchDir("service_ae_store");
    data_dir_ = new std::string(data_scratch_->Sub("synthetic"));
    testing::WriteSmallCollection(*data_dir_, {ShapeCategory::kWorm}).IgnoreError();
    store_ = ModelStore::Open(store_scratch_->Sub("store")).value().release();
    cache_ = new OperatorCache();
    jobs_ = new TrainingJobs(store_, cache_);
    service_ = new LatentService(store_, cache_);
  }
  static void TearDownTestSuite() {
    delete service_;
    delete jobs_;
    delete cache_;
    delete store_;
    delete data_dir_;
    delete data_scratch_;
    delete store_scratch_;
  }

  static TrainJobRequest AutoencoderSpec(const std::string& name) {
    TrainJobRequest spec;
    spec.model_name = name;
    spec.dataset_dir = *data_dir_;
    TrainingRequest& r = spec.training;
    r.kind = ModelKind::kAutoencoder;
    r.dataset_label = "synthetic";
    r.k1 = 8;
    r.k2 = kK2;
    r.latent_features = kFeatures;
    r.network.width = 16;
    r.network.blocks = 1;
    r.network.k_eig = 32;
    r.training.epochs = 2;
    return spec;
  }

  // Waits for the job to end, noting whether it was seen in stage "training" with its epoch and loss.
  struct Watched {
    OperationStatus last;
    bool saw_training = false;
    bool saw_examples = false;
  };
  static Watched Watch(const std::string& id) {
    Watched w;
    w.last = jobs_->Get(id).value();
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::minutes(3);
    while (!w.last.done() && std::chrono::steady_clock::now() < give_up) {
      w.last = jobs_->WaitForChange(id, w.last.revision, std::chrono::milliseconds(500)).value();
      if (w.last.stage == "examples") w.saw_examples = true;
      if (w.last.stage == "training") {
        EXPECT_GE(w.last.epoch, 1);
        EXPECT_LE(w.last.epoch, w.last.epochs);
        EXPECT_EQ(w.last.epochs, 2);
        EXPECT_GE(w.last.loss, 0);
        EXPECT_GE(w.last.step, 1);
        EXPECT_LE(w.last.step, w.last.total_steps);
        w.saw_training = true;
      }
    }
    return w;
  }

  // The category's template, encoded and decoded through the service: the code's shape, and the decoded vertex
  // count against the template's.
  static void ExpectServes(const std::string& name, int rows, int cols) {
    const Dataset dataset = LoadDataset(*data_dir_).value();
    const DatasetCategory& category = dataset.categories.front();
    const TriMesh mesh = LoadShapeMesh(dataset, category.template_shape).value();
    const EncodeResult encoded = service_->Encode(name, 0, mesh, category.name, nullptr).value();
    EXPECT_EQ(encoded.code.model, name);
    EXPECT_EQ(encoded.code.values.rows(), rows);
    EXPECT_EQ(encoded.code.values.cols(), cols);
    EXPECT_TRUE(encoded.code.values.allFinite());
    const DecodeResult decoded = service_->Decode(encoded.code, category.name, encoded.normalization, nullptr).value();
    const auto model = store_->Get(name).value();
    EXPECT_EQ(decoded.mesh.num_vertices(), model->basis->templates.front().mesh.num_vertices());
    EXPECT_TRUE(decoded.mesh.V.allFinite());
  }

  static testing::ScratchDir* data_scratch_;
  static testing::ScratchDir* store_scratch_;
  static std::string* data_dir_;
  static ModelStore* store_;
  static OperatorCache* cache_;
  static TrainingJobs* jobs_;
  static LatentService* service_;
};
testing::ScratchDir* AutoencoderJobsTest::data_scratch_ = nullptr;
testing::ScratchDir* AutoencoderJobsTest::store_scratch_ = nullptr;
std::string* AutoencoderJobsTest::data_dir_ = nullptr;
ModelStore* AutoencoderJobsTest::store_ = nullptr;
OperatorCache* AutoencoderJobsTest::cache_ = nullptr;
TrainingJobs* AutoencoderJobsTest::jobs_ = nullptr;
LatentService* AutoencoderJobsTest::service_ = nullptr;

TEST_F(AutoencoderJobsTest, TrainsPublishesAndServesASpectralAutoencoder) {
  const Watched w = Watch(jobs_->Start(AutoencoderSpec("ae")).value().id);
  ASSERT_EQ(w.last.state, OperationState::kSucceeded) << w.last.error;
  EXPECT_TRUE(w.saw_examples);
  EXPECT_TRUE(w.saw_training);
  EXPECT_EQ(w.last.result_version, 1);
  const auto model = store_->Get("ae").value();
  EXPECT_EQ(model->manifest.kind, "autoencoder");
  EXPECT_EQ(model->manifest.name, "ae");
  const nlohmann::json config = nlohmann::json::parse(model->manifest.config_json);
  EXPECT_EQ(config.at("latent_rows"), kK2);
  EXPECT_EQ(config.at("latent_cols"), kFeatures);
  EXPECT_TRUE(nlohmann::json::parse(model->manifest.metrics_json).contains("final_training_loss"));
  EXPECT_EQ(nlohmann::json::parse(model->manifest.training_json).at("epochs_run"), 2);
  ExpectServes("ae", kK2, kFeatures);
}

// A store opened as the server opens it (check_loaded: the codec must load) refuses an autoencoder version whose
// manifest is intact and re-checksummed but names a network its weights do not fit, and a version whose weights
// changed after it was loaded is refused at the codec's read, not served.
TEST_F(AutoencoderJobsTest, AVersionIsLoadedCompletelyBeforeItIsListed) {
  const Watched w = Watch(jobs_->Start(AutoencoderSpec("ae-checked")).value().id);
  ASSERT_EQ(w.last.state, OperationState::kSucceeded) << w.last.error;
  const std::string source = store_->Get("ae-checked").value()->directory;

  testing::ScratchDir scratch("service_test_checked_store");
  const std::string root = scratch.Sub("store");
  std::filesystem::create_directories(root + "/ae-checked");
  std::filesystem::copy(source, root + "/ae-checked/1", std::filesystem::copy_options::recursive);
  std::filesystem::copy(source, root + "/ae-checked/2", std::filesystem::copy_options::recursive);
  const std::string manifest_path = root + "/ae-checked/2/manifest.json";
  nlohmann::json manifest = nlohmann::json::parse(ReadFileToString(manifest_path).value());
  manifest["version"] = 2;
  manifest["config"]["width"] = 24;  // a valid network, but not the one the weights are for
  manifest["manifest_xxh3_128"] = ManifestChecksum(manifest.dump()).value();
  ASSERT_TRUE(WriteFileAtomically(manifest_path, manifest.dump(2)).ok());

  ModelStoreOptions options;
  options.check_loaded = [](const StoredModel& model) { return CheckStoredModelLoads(model); };
  auto checked = ModelStore::Open(root, options).value();
  ASSERT_TRUE(checked->Rescan().ok());
  EXPECT_EQ(checked->Versions("ae-checked"), std::vector<int64_t>{1});
  ASSERT_EQ(checked->Refused().size(), 1u);
  EXPECT_EQ(checked->Refused().front().version, 2);
  // Without the complete load the store would list v2 as the newest, and every Encode of it would fail.
  auto unchecked = ModelStore::Open(root).value();
  ASSERT_TRUE(unchecked->Rescan().ok());
  EXPECT_EQ(unchecked->Versions("ae-checked"), (std::vector<int64_t>{1, 2}));

  // v1's weights replaced after it was loaded (same size, one byte off): the codec's read refuses them.
  const std::string weights = root + "/ae-checked/1/" + kAutoencoderWeightsFile;
  std::string bytes = ReadFileToString(weights).value();
  bytes[bytes.size() / 2] ^= 0x5A;
  ASSERT_TRUE(WriteFileAtomically(weights, bytes).ok());
  LatentService service(checked.get(), cache_);
  const Dataset dataset = LoadDataset(*data_dir_).value();
  const DatasetCategory& category = dataset.categories.front();
  const absl::Status encoded =
      service.Encode("ae-checked", 0, LoadShapeMesh(dataset, category.template_shape).value(), category.name, nullptr)
          .status();
  EXPECT_TRUE(absl::IsDataLoss(encoded)) << encoded;
}

TEST_F(AutoencoderJobsTest, AModelTrainedInBFloat16IsServedInBFloat16) {
  TrainJobRequest spec = AutoencoderSpec("ae-bf16");
  spec.training.training.matmul_precision = nn::MatmulPrecision::kBFloat16;
  const Watched w = Watch(jobs_->Start(spec).value().id);
  ASSERT_EQ(w.last.state, OperationState::kSucceeded) << w.last.error;
  const Dataset dataset = LoadDataset(*data_dir_).value();
  const DatasetCategory& category = dataset.categories.front();
  const TriMesh mesh = LoadShapeMesh(dataset, category.template_shape).value();
  // The shared service serves each model in its training precision; this one forces float32 on every model.
  LatentServiceOptions forced;
  forced.matmul_precision = nn::MatmulPrecision::kFloat32;
  const LatentService float32_service(store_, cache_, forced);
  const Eigen::MatrixXd served = service_->Encode("ae-bf16", 0, mesh, category.name, nullptr).value().code.values;
  const Eigen::MatrixXd float32 = float32_service.Encode("ae-bf16", 0, mesh, category.name, nullptr).value().code.values;
  if (nn::CpuHasNativeBFloat16()) {
    EXPECT_NE(served, float32);
    EXPECT_LT((served - float32).norm(), 0.05 * float32.norm());
  } else {
    EXPECT_EQ(served, float32);  // bfloat16 would only be emulated here: float32 serves it
  }
  // What ListModels reports is what the loaded codec runs in.
  const std::shared_ptr<const StoredModel> stored = store_->Get("ae-bf16").value();
  const std::string native = nn::CpuHasNativeBFloat16() ? "bfloat16" : "float32";
  EXPECT_EQ(service_->ServedArithmeticOf(*stored), native);
  EXPECT_EQ(service_->Resolve("ae-bf16", 0).value().codec->arithmetic(), native);
  EXPECT_EQ(float32_service.ServedArithmeticOf(*stored), "float32");
  EXPECT_EQ(float32_service.Resolve("ae-bf16", 0).value().codec->arithmetic(), "float32");
  // The float32 model of the same data stays float32 whatever the thread's precision.
  const Watched plain = Watch(jobs_->Start(AutoencoderSpec("ae-f32")).value().id);
  ASSERT_EQ(plain.last.state, OperationState::kSucceeded) << plain.last.error;
  const nn::ScopedMatmulPrecision scope(nn::MatmulPrecision::kBFloat16);
  EXPECT_EQ(service_->Encode("ae-f32", 0, mesh, category.name, nullptr).value().code.values,
            float32_service.Encode("ae-f32", 0, mesh, category.name, nullptr).value().code.values);
  EXPECT_EQ(service_->ServedArithmeticOf(*store_->Get("ae-f32").value()), "float32");
  EXPECT_EQ(service_->Resolve("ae-f32", 0).value().codec->arithmetic(), "float32");
}

TEST_F(AutoencoderJobsTest, GlobalPoolingGivesAOneRowCode) {
  TrainJobRequest spec = AutoencoderSpec("ae-global");
  spec.training.kind = ModelKind::kGlobalPooling;
  const Watched w = Watch(jobs_->Start(spec).value().id);
  ASSERT_EQ(w.last.state, OperationState::kSucceeded) << w.last.error;
  const std::shared_ptr<const StoredModel> stored = store_->Get("ae-global").value();
  EXPECT_EQ(stored->manifest.kind, "autoencoder");  // stored as an autoencoder with global pooling
  EXPECT_EQ(StoredModelKind(stored->manifest).value(), ModelKind::kGlobalPooling);
  ExpectServes("ae-global", 1, kFeatures);
}

TEST_F(AutoencoderJobsTest, CancelDuringTrainingPublishesNothing) {
  TrainJobRequest spec = AutoencoderSpec("ae-cancelled");
  spec.training.training.epochs = 10000;  // far longer than the test waits
  const std::string id = jobs_->Start(spec).value().id;
  OperationStatus status = jobs_->Get(id).value();
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::minutes(2);
  while (!status.done() && status.stage != "training" && std::chrono::steady_clock::now() < give_up) {
    status = jobs_->WaitForChange(id, status.revision, std::chrono::milliseconds(500)).value();
  }
  ASSERT_EQ(status.stage, "training") << status.error;
  EXPECT_EQ(status.epochs, 10000);
  jobs_->Cancel(id).IgnoreError();
  const Watched w = [&] {
    Watched out;
    out.last = jobs_->Get(id).value();
    const auto stop_by = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (!out.last.done() && std::chrono::steady_clock::now() < stop_by) {
      out.last = jobs_->WaitForChange(id, out.last.revision, std::chrono::milliseconds(500)).value();
    }
    return out;
  }();
  EXPECT_EQ(w.last.state, OperationState::kCancelled);
  EXPECT_EQ(w.last.error.code(), absl::StatusCode::kCancelled);
  EXPECT_TRUE(store_->Versions("ae-cancelled").empty());
  EXPECT_EQ(store_->Get("ae-cancelled").status().code(), absl::StatusCode::kNotFound);
}

TEST_F(AutoencoderJobsTest, StartRefusesBadAutoencoderSettings) {
  auto refused = [](const std::function<void(TrainingRequest&)>& change, const std::string& what) {
    TrainJobRequest spec = AutoencoderSpec("ae-bad");
    change(spec.training);
    EXPECT_EQ(jobs_->Start(spec).status().code(), absl::StatusCode::kInvalidArgument) << what;
  };
  refused([](TrainingRequest& r) { r.network.width = 0; }, "width 0");
  refused([](TrainingRequest& r) { r.network.blocks = 0; }, "blocks 0");
  refused([](TrainingRequest& r) { r.latent_features = -1; }, "latent features -1");
  refused([](TrainingRequest& r) { r.network.k_eig = 0; }, "k_eig 0");
  refused([](TrainingRequest& r) { r.training.epochs = 0; }, "epochs 0");
  refused([](TrainingRequest& r) { r.training.epochs = -5; }, "epochs -5");
  refused([](TrainingRequest& r) { r.training.epochs = kMaxTrainingEpochs + 1; }, "epochs over the cap");
  refused([](TrainingRequest& r) { r.training.learning_rate = 0; }, "learning rate 0");
  refused([](TrainingRequest& r) { r.training.lr_gamma = std::nan(""); }, "lr gamma NaN");
  refused([](TrainingRequest& r) { r.distance_loss_weight = -1; }, "distance loss weight -1");
  refused([](TrainingRequest& r) { r.training.lr_step_epochs = -1; }, "lr step -1");
  refused([](TrainingRequest& r) { r.detail = "template"; }, "a linear decoder detail");
  refused([](TrainingRequest& r) {
    r.kind = ModelKind::kLinear;
    r.learned_options_given = true;
  }, "autoencoder options for a linear model");
  EXPECT_TRUE(store_->Versions("ae-bad").empty());
}

// Waits for the end of operation `id` in `jobs`; with `until`, returns as soon as it holds.
OperationStatus WaitFor(TrainingJobs& jobs, const std::string& id,
                        const std::function<bool(const OperationStatus&)>& until = nullptr) {
  OperationStatus status = jobs.Get(id).value();
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::minutes(3);
  while (!status.done() && !(until && until(status)) && std::chrono::steady_clock::now() < give_up) {
    status = jobs.WaitForChange(id, status.revision, std::chrono::milliseconds(500)).value();
  }
  return status;
}

TEST_F(AutoencoderJobsTest, AnEndedOperationIsStillKnownAfterARestart) {
  testing::ScratchDir scratch("service_test_records");
  TrainingJobsOptions options;
  options.records_dir = scratch.Sub("ops");
  std::string id;
  int64_t version = 0;
  {
    TrainingJobs jobs(store_, cache_, options);
    TrainJobRequest spec = AutoencoderSpec("ae-recorded");
    spec.training.kind = ModelKind::kLinear;
    spec.training.learned_options_given = false;
    id = jobs.Start(spec).value().id;
    const OperationStatus done = WaitFor(jobs, id);
    ASSERT_EQ(done.state, OperationState::kSucceeded) << done.error;
    version = done.result_version;
  }
  TrainingJobs restarted(store_, cache_, options);
  EXPECT_TRUE(restarted.recovered().empty());
  const OperationStatus after = restarted.Get(id).value();
  EXPECT_EQ(after.state, OperationState::kSucceeded);
  EXPECT_EQ(after.result_version, version);
  EXPECT_EQ(after.model_name, "ae-recorded");
  // A new operation of the restarted process never gets an id of the old one.
  const std::string second = restarted.Start(AutoencoderSpec("ae-recorded-2")).value().id;
  EXPECT_NE(second, id);
  ASSERT_TRUE(restarted.Cancel(second).ok());
  EXPECT_EQ(WaitFor(restarted, second).state, OperationState::kCancelled);
  EXPECT_TRUE(absl::IsFailedPrecondition(restarted.Resumable(id).status()));
}

// A job stopped by the server's shutdown in its training stage is INTERRUPTED, the restarted process reports it so,
// and a resumption (same id) continues from its last epoch checkpoint to a published model. Its uploaded dataset
// lives in the operation's files until it ends.
TEST_F(AutoencoderJobsTest, AnInterruptedTrainingResumesFromItsCheckpoint) {
  testing::ScratchDir scratch("service_test_records");
  TrainingJobsOptions options;
  options.records_dir = scratch.Sub("ops");
  const std::string upload = scratch.Sub("upload-1");
  std::filesystem::copy(*data_dir_, upload, std::filesystem::copy_options::recursive);
  TrainJobRequest spec = AutoencoderSpec("ae-resumed");
  spec.training.training.epochs = 300;  // ~10 ms each here: long enough to stop it in the middle
  spec.dataset_dir = upload;
  spec.remove_dataset_dir_when_done = true;
  spec.front_end_request = "the front end's own request";
  std::string id;
  {
    TrainingJobs jobs(store_, cache_, options);
    id = jobs.Start(spec).value().id;
    EXPECT_FALSE(std::filesystem::exists(upload));  // moved into the operation's files
    const OperationStatus at_epoch_3 =
        WaitFor(jobs, id, [](const OperationStatus& s) { return s.stage == "training" && s.epoch >= 3; });
    ASSERT_FALSE(at_epoch_3.done()) << at_epoch_3.error;
    jobs.Shutdown();
    const OperationStatus stopped = jobs.Get(id).value();
    EXPECT_EQ(stopped.state, OperationState::kInterrupted);
    EXPECT_THAT(std::string(stopped.error.message()), ::testing::HasSubstr("resume_operation " + id));
  }
  EXPECT_TRUE(store_->Versions("ae-resumed").empty());

  TrainingJobs restarted(store_, cache_, options);
  ASSERT_EQ(restarted.recovered().size(), 1u);
  EXPECT_EQ(restarted.recovered()[0].status.id, id);
  EXPECT_EQ(restarted.Get(id).value().state, OperationState::kInterrupted);
  const OperationRecord record = restarted.Resumable(id).value();
  EXPECT_EQ(record.front_end_request, "the front end's own request");
  EXPECT_TRUE(record.owns_dataset);
  EXPECT_TRUE(std::filesystem::is_directory(record.dataset_dir));

  TrainJobRequest resume = AutoencoderSpec("");
  resume.training.training.epochs = 300;
  resume.resume_operation = id;
  resume.dataset_dir = record.dataset_dir;
  resume.remove_dataset_dir_when_done = true;
  const OperationStatus queued = restarted.Start(resume).value();
  EXPECT_EQ(queued.id, id);
  EXPECT_EQ(queued.resumptions, 1);
  const OperationStatus done = WaitFor(restarted, id);
  ASSERT_EQ(done.state, OperationState::kSucceeded) << done.error;
  const auto model = store_->Get("ae-resumed").value();
  const nlohmann::json training = nlohmann::json::parse(model->manifest.training_json);
  EXPECT_GE(training.at("resumed_from_epoch").get<int>(), 2);
  EXPECT_EQ(training.at("epochs_run").get<int>() + training.at("resumed_from_epoch").get<int>(), 300);
  EXPECT_FALSE(std::filesystem::exists(record.dataset_dir));  // the ended operation's files are gone
  // Ended: not resumable again; and a second resumption of an unknown id is NotFound.
  EXPECT_TRUE(absl::IsFailedPrecondition(restarted.Resumable(id).status()));
  resume.resume_operation = OperationRecords::NewId();
  EXPECT_TRUE(absl::IsNotFound(restarted.Start(resume).status()));
}

TEST_F(AutoencoderJobsTest, CancellingAnInterruptedOperationFreesItsFiles) {
  testing::ScratchDir scratch("service_test_records");
  TrainingJobsOptions options;
  options.records_dir = scratch.Sub("ops");
  TrainJobRequest spec = AutoencoderSpec("ae-given-up");
  spec.training.training.epochs = 50;
  std::string id;
  {
    TrainingJobs jobs(store_, cache_, options);
    id = jobs.Start(spec).value().id;
    WaitFor(jobs, id, [](const OperationStatus& s) { return s.stage == "training"; });
    jobs.Shutdown();
  }
  TrainingJobs restarted(store_, cache_, options);
  const std::string files = options.records_dir + "/" + id;
  EXPECT_TRUE(std::filesystem::exists(files));
  const OperationStatus cancelled = restarted.Cancel(id).value();
  EXPECT_EQ(cancelled.state, OperationState::kCancelled);
  EXPECT_FALSE(std::filesystem::exists(files));
  EXPECT_EQ(restarted.Get(id).value().state, OperationState::kCancelled);
}

}  // namespace
}  // namespace meshae
