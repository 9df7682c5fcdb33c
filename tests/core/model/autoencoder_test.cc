// The learned autoencoder on a small synthetic collection (3 categories, 3 shapes each, ~500 vertices): training
// lowers the loss and the reconstruction beats the untrained network by a wide margin; the model's weights and a
// whole store-layout model directory reload bit for bit; global pooling is the mass-weighted mean; a resumed
// training repeats the straight one; cancellation, bad examples and mismatched weights are refused.
#include "core/model/autoencoder_model.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/common/status_macros.h"
#include "core/common/timer.h"
#include "core/data/dataset.h"
#include "core/data/synthetic_collection.h"
#include "core/model/autoencoder_examples.h"
#include "core/model/autoencoder_model_internal.h"
#include "core/model/autoencoder_training.h"
#include "core/model/basis_builder.h"
#include "core/model/linear_codec_model.h"
#include "core/service/codec_loader.h"
#include "core/service/model_trainer.h"
#include "core/store/model_store.h"
#include "core/nn/matmul_precision.h"
#include "core/nn/operator_tensors.h"
#include "core/distributed/data_parallel.h"
#include "core/distributed/step_shard.h"
#include "tests/testing/rank_threads.h"
#include "tests/testing/scratch_dir.h"

namespace meshae {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

AutoencoderConfig SmallConfig() {
  AutoencoderConfig c;
  c.latent_features = 8;
  c.width = 32;
  c.blocks = 2;
  c.k_eig = 32;
  c.seed = 7;
  return c;
}

AutoencoderTrainingOptions FewEpochs(int epochs) {
  AutoencoderTrainingOptions o;
  o.epochs = epochs;
  o.learning_rate = 3e-3;
  o.seed = 11;
  return o;
}

class AutoencoderTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::ScratchDir("autoencoder_test");
    SyntheticCollectionOptions options;
    options.seed = 5;
    options.shapes_per_category = 3;
    options.min_vertices = 520;
    options.max_vertices = 600;
    options.num_landmarks = 64;
    options.num_threads = 2;
    absl::StatusOr<SyntheticCollection> collection = GenerateSyntheticCollection(options);
    ASSERT_TRUE(collection.ok()) << collection.status();
    ASSERT_TRUE(WriteSyntheticCollection(*collection, dir_->Sub("data")).ok());
    absl::StatusOr<Dataset> dataset = LoadDataset(dir_->Sub("data"));
    ASSERT_TRUE(dataset.ok()) << dataset.status();
    dataset_ = new Dataset(*std::move(dataset));
    cache_ = new OperatorCache();
    build_ = new BasisBuildOptions();
    build_->cache = cache_;
    build_->k1 = 12;
    build_->k2 = 10;
    build_->template_k_eig = 32;
    absl::StatusOr<BuiltBasis> built = BuildLatentBasis(*dataset_, Split().train, *build_);
    ASSERT_TRUE(built.ok()) << built.status();
    basis_ = new std::shared_ptr<const SavedBasis>(std::make_shared<const SavedBasis>(built->basis));
    absl::StatusOr<std::vector<AutoencoderExample>> examples =
        BuildAutoencoderExamples(*dataset_, Split().train, **basis_, *build_, *cache_);
    ASSERT_TRUE(examples.ok()) << examples.status();
    examples_ = new std::vector<AutoencoderExample>(*std::move(examples));
  }
  static void TearDownTestSuite() {
    delete examples_;
    delete basis_;
    delete build_;
    delete cache_;
    delete dataset_;
    delete dir_;
  }
  static const DatasetSplit& Split() { return *dataset_->Split("default").value(); }
  static std::shared_ptr<AutoencoderModel> Fresh(AutoencoderConfig config = SmallConfig()) {
    absl::StatusOr<std::shared_ptr<AutoencoderModel>> model = AutoencoderModel::Create(*basis_, config);
    EXPECT_TRUE(model.ok()) << model.status();
    return *model;
  }
  // A one-epoch model of the fixture's data made by the trainer (as `meshae-lab train` makes one), named tiny,
  // version 1, written as the model directory `dir`.
  static absl::StatusOr<TrainedModel> TrainAndWrite(const std::string& dir,
                                                    nn::MatmulPrecision precision = nn::MatmulPrecision::kFloat32) {
    ModelTrainingSpec spec;
    spec.kind = ModelKind::kAutoencoder;
    spec.split = "default";
    spec.autoencoder = SmallConfig();
    spec.training = FewEpochs(1);
    spec.training.matmul_precision = precision;
    spec.build = *build_;
    MESHAE_ASSIGN_OR_RETURN(const Dataset dataset, LoadDataset(dir_->Sub("data")));
    MESHAE_ASSIGN_OR_RETURN(TrainedModel trained, TrainModel(dataset, spec, *cache_));
    trained.manifest.name = "tiny";
    trained.manifest.version = 1;
    MESHAE_RETURN_IF_ERROR(WriteModelDirectory(dir, trained.manifest, trained.basis_or_null(), trained.write_files).status());
    return trained;
  }
  // The message a fresh model's training fails with under `options` (empty when it trains).
  static std::string TrainingError(const AutoencoderTrainingOptions& options) {
    return std::string(TrainAutoencoder(*Fresh(), *examples_, options).status().message());
  }
  static double MeanLoss(const AutoencoderModel& model) {
    double sum = 0;
    for (const AutoencoderExample& e : *examples_) sum += AutoencoderLoss(model, e).value();
    return sum / examples_->size();
  }
  // The paper's metric on the split's test shapes.
  static double TestError(const LatentCodec& codec) {
    double sum = 0;
    for (int shape : Split().test) {
      absl::StatusOr<PreparedShape> p = PrepareShape(*dataset_, shape, **basis_, *build_, *cache_);
      EXPECT_TRUE(p.ok()) << p.status();
      const Eigen::MatrixXd z = codec.Encode(*p->example.ops, p->example.Ytilde, p->example.xyz).value();
      const VertexMatrix decoded = codec.Decode(p->example.template_index, z).value();
      const BoundingBox& box = (*basis_)->templates[p->example.template_index].metric_box;
      sum += BoxNormalizedSquaredError(p->normalization.Undo(decoded), p->file_target, box).value().sum;
    }
    return sum / Split().test.size();
  }

  static testing::ScratchDir* dir_;
  static Dataset* dataset_;
  static OperatorCache* cache_;
  static BasisBuildOptions* build_;
  static std::shared_ptr<const SavedBasis>* basis_;
  static std::vector<AutoencoderExample>* examples_;
};
testing::ScratchDir* AutoencoderTest::dir_ = nullptr;
Dataset* AutoencoderTest::dataset_ = nullptr;
OperatorCache* AutoencoderTest::cache_ = nullptr;
BasisBuildOptions* AutoencoderTest::build_ = nullptr;
std::shared_ptr<const SavedBasis>* AutoencoderTest::basis_ = nullptr;
std::vector<AutoencoderExample>* AutoencoderTest::examples_ = nullptr;

TEST_F(AutoencoderTest, CodeShapesFollowThePooling) {
  std::shared_ptr<AutoencoderModel> spectral = Fresh();
  EXPECT_EQ(spectral->code_rows(), 10);
  EXPECT_EQ(spectral->code_cols(), 8);
  const AutoencoderExample& e = examples_->front();
  const Eigen::MatrixXd z = spectral->Encode(*e.ops, e.Ytilde, e.xyz).value();
  EXPECT_EQ(z.rows(), 10);
  EXPECT_EQ(z.cols(), 8);
  const VertexMatrix xyz = spectral->Decode(e.template_index, z).value();
  EXPECT_EQ(xyz.rows(), (*basis_)->templates[e.template_index].mesh.V.rows());

  AutoencoderConfig global = SmallConfig();
  global.pooling = PoolingKind::kGlobal;
  std::shared_ptr<AutoencoderModel> pooled = Fresh(global);
  EXPECT_EQ(pooled->code_rows(), 1);
  const Eigen::MatrixXd g = pooled->Encode(*e.ops, e.Ytilde, e.xyz).value();
  ASSERT_EQ(g.rows(), 1);
  // Global pooling is the mass-weighted mean of the encoder's per-vertex features.
  AutoencoderModel::Impl& impl = pooled->impl();
  torch::NoGradGuard no_grad;
  const nn::OperatorTensors ops = nn::ToOperatorTensors(*e.ops, global.k_eig).value();
  const Eigen::MatrixXd features = nn::ToEigen(impl.network->encoder(nn::ToTensor(Eigen::MatrixXd(e.xyz)), ops));
  const Eigen::RowVectorXd mean = (e.ops->mass.transpose() * features) / e.ops->mass.sum();
  EXPECT_LT((g.row(0) - mean).norm(), 1e-4 * (1 + mean.norm()));
}

// With xyz_in_code the code's last three columns are the linear codec's code of the same shape (same basis, same
// pooling), the other F - 3 the network's; the code keeps its shape, the network loses the 3 output columns' weights.
TEST_F(AutoencoderTest, XyzInCodeCarriesTheLinearCodecsCode) {
  AutoencoderConfig config = SmallConfig();
  config.xyz_in_code = true;
  std::shared_ptr<AutoencoderModel> model = Fresh(config);
  EXPECT_EQ(model->code_cols(), config.latent_features);
  EXPECT_EQ(model->parameter_count(), Fresh()->parameter_count() - 3 * (config.width + 1));
  absl::StatusOr<LinearCodecModel> linear = LinearCodecModel::Create(*basis_, CodecDetail::kNone);
  ASSERT_TRUE(linear.ok()) << linear.status();
  for (const AutoencoderExample& e : *examples_) {
    const Eigen::MatrixXd z = model->Encode(*e.ops, e.Ytilde, e.xyz).value();
    const Eigen::MatrixXd linear_code = linear->Encode(*e.ops, e.Ytilde, e.xyz).value();
    ASSERT_EQ(z.rows(), linear_code.rows());
    ASSERT_EQ(linear_code.cols(), 3);
    const Eigen::MatrixXd carried = z.rightCols(3);
    EXPECT_LT((carried - linear_code).norm(), 1e-4 * linear_code.norm()) << e.name;
  }
  // The learned columns still depend on the network: another seed changes them, not the carried ones.
  config.seed = 8;
  std::shared_ptr<AutoencoderModel> other = Fresh(config);
  const AutoencoderExample& e = examples_->front();
  const Eigen::MatrixXd a = model->Encode(*e.ops, e.Ytilde, e.xyz).value();
  const Eigen::MatrixXd b = other->Encode(*e.ops, e.Ytilde, e.xyz).value();
  EXPECT_GT((a.leftCols(5) - b.leftCols(5)).norm(), 1e-3 * a.leftCols(5).norm());
  EXPECT_LT((a.rightCols(3) - b.rightCols(3)).norm(), 1e-6 * (1 + a.rightCols(3).norm()));
  // It trains like the paper's model.
  const double before = MeanLoss(*model);
  ASSERT_TRUE(TrainAutoencoder(*model, *examples_, FewEpochs(4)).ok());
  EXPECT_LT(MeanLoss(*model), 0.5 * before);
}

// With estimated (axiomatic) maps, training targets follow those maps but an evaluation still scores against the
// ground truth: the same target as with ground-truth maps, to the bit.
TEST_F(AutoencoderTest, EvaluationTargetsAreTheGroundTruthWhateverTheMaps) {
  const int shape = Split().test.front();
  BasisBuildOptions axiomatic = *build_;
  axiomatic.maps = PointMapSource::kAxiomatic;
  PrepareShapeOptions scoring;
  scoring.ground_truth_target = true;
  absl::StatusOr<PreparedShape> truth = PrepareShape(*dataset_, shape, **basis_, *build_, *cache_);
  absl::StatusOr<PreparedShape> scored = PrepareShape(*dataset_, shape, **basis_, axiomatic, *cache_, scoring);
  absl::StatusOr<PreparedShape> trained = PrepareShape(*dataset_, shape, **basis_, axiomatic, *cache_);
  ASSERT_TRUE(truth.ok()) << truth.status();
  ASSERT_TRUE(scored.ok()) << scored.status();
  ASSERT_TRUE(trained.ok()) << trained.status();
  EXPECT_EQ(scored->file_target, truth->file_target);
  EXPECT_EQ(scored->example.target, truth->example.target);
  ASSERT_EQ(trained->example.target.rows(), truth->example.target.rows());
  EXPECT_NE(trained->example.target, truth->example.target) << "the axiomatic map matched every vertex exactly";

  // Operators on request: the linear codec's evaluation needs no gradients.
  PrepareShapeOptions plain;
  MeshOperatorOptions no_gradients;
  no_gradients.k_eig = build_->k1;
  no_gradients.compute_gradients = false;
  plain.operators = no_gradients;
  absl::StatusOr<PreparedShape> light = PrepareShape(*dataset_, shape, **basis_, *build_, *cache_, plain);
  ASSERT_TRUE(light.ok()) << light.status();
  EXPECT_EQ(light->example.ops->evecs.cols(), build_->k1);
  EXPECT_EQ(light->example.ops->frames.basis_x.rows(), 0);
  EXPECT_EQ(light->example.target, truth->example.target);
}

TEST_F(AutoencoderTest, TrainingLowersTheLossAndBeatsTheUntrainedNetwork) {
  std::shared_ptr<AutoencoderModel> untrained = Fresh();
  std::shared_ptr<AutoencoderModel> model = Fresh();
  const double before = MeanLoss(*model);
  absl::StatusOr<TrainingReport> report = TrainAutoencoder(*model, *examples_, FewEpochs(12));
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_EQ(report->epoch_losses.size(), 12u);
  EXPECT_LT(report->epoch_losses.back(), 0.5 * report->epoch_losses.front());
  const double after = MeanLoss(*model);
  EXPECT_LT(after, 0.2 * before) << "before " << before << " after " << after;
  const double untrained_error = TestError(*untrained), trained_error = TestError(*model);
  EXPECT_LT(trained_error, 0.3 * untrained_error) << "untrained " << untrained_error << " trained " << trained_error;
}

// Rotation augmentation: a network trained on randomly turned copies reconstructs turned inputs (input and target
// turned alike) far better than the same network trained on the collection as it is.
TEST_F(AutoencoderTest, RotationAugmentationGeneralisesToTurnedInputs) {
  auto turned = [](const std::vector<AutoencoderExample>& in, double angle) {
    const Eigen::Matrix3d r = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
    std::vector<AutoencoderExample> out = in;
    for (AutoencoderExample& e : out) {
      e.xyz = e.xyz * r.transpose();
      e.target = e.target * r.transpose();
    }
    return out;
  };
  AutoencoderTrainingOptions augmented = FewEpochs(8);
  augmented.augment_rotation_axis = 1;
  std::shared_ptr<AutoencoderModel> plain_model = Fresh(), augmented_model = Fresh();
  ASSERT_TRUE(TrainAutoencoder(*plain_model, *examples_, FewEpochs(8)).ok());
  absl::StatusOr<TrainingReport> report = TrainAutoencoder(*augmented_model, *examples_, augmented);
  ASSERT_TRUE(report.ok()) << report.status();
  double plain_loss = 0, augmented_loss = 0;
  for (const double angle : {M_PI / 2, M_PI}) {
    for (const AutoencoderExample& e : turned(*examples_, angle)) {
      plain_loss += AutoencoderLoss(*plain_model, e).value();
      augmented_loss += AutoencoderLoss(*augmented_model, e).value();
    }
  }
  RecordProperty("plain_loss", std::to_string(plain_loss));
  RecordProperty("augmented_loss", std::to_string(augmented_loss));
  EXPECT_LT(augmented_loss, 0.5 * plain_loss) << "plain " << plain_loss << " augmented " << augmented_loss;

  AutoencoderTrainingOptions bad = FewEpochs(1);
  bad.augment_rotation_axis = 3;
  EXPECT_THAT(TrainingError(bad), HasSubstr("augment_rotation_axis"));
}

// Stretch augmentation reaches the training steps (other losses than the plain run, still falling) and is refused
// outside [0, 1]. (Whether it helps is a question for full trainings: docs/results.md.)
TEST_F(AutoencoderTest, ScaleAugmentationChangesTheStepsAndIsChecked) {
  AutoencoderTrainingOptions augmented = FewEpochs(6);
  augmented.augment_scale = 0.3;
  absl::StatusOr<TrainingReport> plain = TrainAutoencoder(*Fresh(), *examples_, FewEpochs(6));
  absl::StatusOr<TrainingReport> report = TrainAutoencoder(*Fresh(), *examples_, augmented);
  ASSERT_TRUE(plain.ok() && report.ok()) << report.status();
  EXPECT_NE(report->epoch_losses, plain->epoch_losses);
  EXPECT_LT(report->epoch_losses.back(), 0.5 * report->epoch_losses.front());
  absl::StatusOr<TrainingReport> again = TrainAutoencoder(*Fresh(), *examples_, augmented);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->epoch_losses, report->epoch_losses);  // seeded: the same stretches

  for (const double bad_scale : {-0.1, 1.5, std::nan("")}) {
    AutoencoderTrainingOptions bad = FewEpochs(1);
    bad.augment_scale = bad_scale;
    EXPECT_THAT(TrainingError(bad), HasSubstr("augment_scale"));
  }
}

TEST(AutoencoderTrainingTest, RandomStretchIsLogUniformWithinTheRange) {
  std::mt19937_64 generator(3);
  const double s = 0.2, lo = 1 / 1.2, hi = 1.2;
  double min_factor = 10, max_factor = 0, log_sum = 0, below_one = 0;
  const int draws = 20000;
  for (int i = 0; i < draws; ++i) {
    for (const double f : RandomStretch(s, generator)) {
      ASSERT_GE(f, lo);
      ASSERT_LE(f, hi);
      min_factor = std::min(min_factor, f);
      max_factor = std::max(max_factor, f);
      log_sum += std::log(f);
      below_one += f < 1;
    }
  }
  EXPECT_LT(min_factor, lo * 1.001);
  EXPECT_GT(max_factor, hi / 1.001);
  EXPECT_NEAR(log_sum / (3 * draws), 0, 0.003);  // a stretch and its inverse equally likely
  EXPECT_NEAR(below_one / (3 * draws), 0.5, 0.01);
  const std::array<double, 3> a = RandomStretch(s, generator);
  EXPECT_FALSE(a[0] == a[1] && a[1] == a[2]);  // independent axes
  for (const double f : RandomStretch(0, generator)) EXPECT_EQ(f, 1.0);
}

// Weight averaging leaves the optimisation itself alone (the same losses step for step), publishes weights that
// differ from the last iterate yet reconstruct about as well, and survives a resume: the checkpoint carries the
// average, and resuming a finished run without averaging gives back the last iterate.
TEST_F(AutoencoderTest, WeightAveragingPublishesTheAverageAndResumes) {
  testing::ScratchDir dir("autoencoder_average");
  std::shared_ptr<AutoencoderModel> raw = Fresh(), averaged = Fresh();
  const double untrained_loss = MeanLoss(*raw);
  absl::StatusOr<TrainingReport> raw_report = TrainAutoencoder(*raw, *examples_, FewEpochs(4));
  AutoencoderTrainingOptions with_average = FewEpochs(4);
  with_average.weight_average_decay = 0.9;
  with_average.checkpoint_dir = dir.path();
  with_average.checkpoint_every = 2;
  absl::StatusOr<TrainingReport> averaged_report = TrainAutoencoder(*averaged, *examples_, with_average);
  ASSERT_TRUE(raw_report.ok() && averaged_report.ok()) << averaged_report.status();
  for (size_t i = 0; i < raw_report->epoch_losses.size(); ++i) {
    EXPECT_NEAR(averaged_report->epoch_losses[i], raw_report->epoch_losses[i], 1e-4 * raw_report->epoch_losses[i]);
  }
  EXPECT_NE(averaged->SerializeWeights(), raw->SerializeWeights());
  const double raw_loss = MeanLoss(*raw), averaged_loss = MeanLoss(*averaged);
  EXPECT_LT(averaged_loss, 0.2 * untrained_loss) << "untrained " << untrained_loss << " averaged " << averaged_loss;
  EXPECT_LT(averaged_loss, 2 * raw_loss) << "raw " << raw_loss << " averaged " << averaged_loss;

  // The finished checkpoint, resumed with nothing left to run: with averaging it publishes the average again,
  // without it the last iterate (the raw run's weights).
  AutoencoderTrainingOptions finished = with_average;
  finished.resume = true;
  std::shared_ptr<AutoencoderModel> reloaded_average = Fresh(), reloaded_raw = Fresh();
  ASSERT_TRUE(TrainAutoencoder(*reloaded_average, *examples_, finished).ok());
  finished.weight_average_decay = 0;
  ASSERT_TRUE(TrainAutoencoder(*reloaded_raw, *examples_, finished).ok());
  const AutoencoderExample& e = examples_->front();
  const auto code = [&](const AutoencoderModel& m) { return m.Encode(*e.ops, e.Ytilde, e.xyz).value(); };
  EXPECT_TRUE(code(*reloaded_average).isApprox(code(*averaged), 1e-5));
  EXPECT_TRUE(code(*reloaded_raw).isApprox(code(*raw), 1e-3));
  EXPECT_FALSE(code(*reloaded_raw).isApprox(code(*averaged), 1e-3));

  for (const double bad_decay : {-0.5, 1.0, std::nan("")}) {
    AutoencoderTrainingOptions bad = FewEpochs(1);
    bad.weight_average_decay = bad_decay;
    EXPECT_THAT(TrainingError(bad), HasSubstr("weight_average_decay"));
  }
}

TEST_F(AutoencoderTest, WeightsReloadBitForBit) {
  std::shared_ptr<AutoencoderModel> model = Fresh();
  ASSERT_TRUE(TrainAutoencoder(*model, *examples_, FewEpochs(1)).ok());
  const std::string bytes = model->SerializeWeights();
  AutoencoderConfig other_seed = SmallConfig();
  other_seed.seed = 99;
  std::shared_ptr<AutoencoderModel> reloaded = Fresh(other_seed);
  const AutoencoderExample& e = examples_->front();
  const Eigen::MatrixXd z = model->Encode(*e.ops, e.Ytilde, e.xyz).value();
  EXPECT_NE(reloaded->Encode(*e.ops, e.Ytilde, e.xyz).value(), z);
  ASSERT_TRUE(reloaded->LoadWeights(bytes).ok());
  EXPECT_EQ(reloaded->SerializeWeights(), bytes);
  EXPECT_EQ(reloaded->Encode(*e.ops, e.Ytilde, e.xyz).value(), z);
  EXPECT_EQ(reloaded->Decode(e.template_index, z).value(), model->Decode(e.template_index, z).value());
}

TEST_F(AutoencoderTest, ModelDirectoryReloadsAndDecodesTheSame) {
  testing::ScratchDir out("autoencoder_dir");
  absl::StatusOr<TrainedModel> trained = TrainAndWrite(out.Sub("model"));
  ASSERT_TRUE(trained.ok()) << trained.status();
  EXPECT_TRUE(fs::exists(out.Sub("model/weights.bin")));
  EXPECT_TRUE(fs::exists(out.Sub("model/basis/manifest.json")));
  absl::StatusOr<std::shared_ptr<const StoredModel>> loaded = LoadModelDirectory(out.Sub("model"));
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ((*loaded)->manifest.kind, "autoencoder");
  absl::StatusOr<std::shared_ptr<const LatentCodec>> codec = LoadLatentCodec(**loaded);
  ASSERT_TRUE(codec.ok()) << codec.status();
  const AutoencoderExample& e = examples_->front();
  const Eigen::MatrixXd z = trained->autoencoder->Encode(*e.ops, e.Ytilde, e.xyz).value();
  EXPECT_EQ((*codec)->Encode(*e.ops, e.Ytilde, e.xyz).value(), z);
  EXPECT_EQ((*codec)->Decode(e.template_index, z).value(), trained->autoencoder->Decode(e.template_index, z).value());

  // A flipped byte in the weights is caught by the manifest's checksum.
  {
    std::string bytes;
    {
      std::ifstream in(out.Sub("model/weights.bin"), std::ios::binary);
      bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    bytes[bytes.size() / 2] ^= 0x40;
    std::ofstream(out.Sub("model/weights.bin"), std::ios::binary | std::ios::trunc) << bytes;
  }
  absl::StatusOr<std::shared_ptr<const StoredModel>> corrupt = LoadModelDirectory(out.Sub("model"));
  ASSERT_FALSE(corrupt.ok());
  EXPECT_THAT(std::string(corrupt.status().message()), HasSubstr("weights.bin"));
}

TEST_F(AutoencoderTest, InferencePrecisionIsTheModelsOwn) {
  std::shared_ptr<AutoencoderModel> model = Fresh();
  ASSERT_TRUE(TrainAutoencoder(*model, *examples_, FewEpochs(1)).ok());
  const AutoencoderExample& e = examples_->front();
  EXPECT_FALSE(model->inference_precision().has_value());
  Eigen::MatrixXd z_scoped_bf16;
  VertexMatrix xyz_scoped_bf16;
  {
    const nn::ScopedMatmulPrecision scope(nn::MatmulPrecision::kBFloat16);
    z_scoped_bf16 = model->Encode(*e.ops, e.Ytilde, e.xyz).value();
    xyz_scoped_bf16 = model->Decode(e.template_index, z_scoped_bf16).value();
  }
  const Eigen::MatrixXd z_float32 = model->Encode(*e.ops, e.Ytilde, e.xyz).value();
  ASSERT_NE(z_scoped_bf16, z_float32);  // the thread's precision applies while none is set

  // Set on the model, it wins over the calling thread's: the same numbers as under a bfloat16 scope ...
  model->SetInferencePrecision(nn::MatmulPrecision::kBFloat16);
  EXPECT_EQ(model->inference_precision(), nn::MatmulPrecision::kBFloat16);
  EXPECT_EQ(model->Encode(*e.ops, e.Ytilde, e.xyz).value(), z_scoped_bf16);
  EXPECT_EQ(model->Decode(e.template_index, z_scoped_bf16).value(), xyz_scoped_bf16);
  EXPECT_EQ(nn::CurrentMatmulPrecision(), nn::MatmulPrecision::kFloat32);  // ... and the thread's is restored
  // ... and a float32 model stays float32 inside a bfloat16 scope.
  model->SetInferencePrecision(nn::MatmulPrecision::kFloat32);
  const nn::ScopedMatmulPrecision scope(nn::MatmulPrecision::kBFloat16);
  EXPECT_EQ(model->Encode(*e.ops, e.Ytilde, e.xyz).value(), z_float32);
}

TEST_F(AutoencoderTest, StoredModelIsServedInItsTrainingPrecision) {
  testing::ScratchDir out("autoencoder_precision");
  ASSERT_TRUE(TrainAndWrite(out.Sub("model"), nn::MatmulPrecision::kBFloat16).ok());
  absl::StatusOr<std::shared_ptr<const StoredModel>> loaded = LoadModelDirectory(out.Sub("model"));
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(TrainedMatmulPrecision((*loaded)->manifest).value(), nn::MatmulPrecision::kBFloat16);

  // Unforced, the codec multiplies as it was trained (float32 on a CPU that would only emulate bfloat16).
  const nn::MatmulPrecision expected =
      nn::CpuHasNativeBFloat16() ? nn::MatmulPrecision::kBFloat16 : nn::MatmulPrecision::kFloat32;
  EXPECT_EQ(ServingMatmulPrecision(nn::MatmulPrecision::kBFloat16), expected);
  EXPECT_EQ(ServingMatmulPrecision(nn::MatmulPrecision::kFloat32), nn::MatmulPrecision::kFloat32);
  absl::StatusOr<std::shared_ptr<const LatentCodec>> served = LoadLatentCodec(**loaded);
  ASSERT_TRUE(served.ok()) << served.status();
  const auto* served_model = dynamic_cast<const AutoencoderModel*>(served->get());
  ASSERT_NE(served_model, nullptr);
  EXPECT_EQ(served_model->inference_precision(), expected);
  // ServedArithmetic says so without loading it, as the codec does once loaded.
  const std::string expected_name(nn::MatmulPrecisionName(expected));
  EXPECT_EQ(ServedArithmetic((*loaded)->manifest).value(), expected_name);
  EXPECT_EQ((*served)->arithmetic(), expected_name);
  EXPECT_EQ(ServedArithmetic((*loaded)->manifest, CodecLoadOptions{nn::MatmulPrecision::kFloat32}).value(), "float32");
  // Forced, every model takes the one asked for.
  absl::StatusOr<std::shared_ptr<const LatentCodec>> forced =
      LoadLatentCodec(**loaded, CodecLoadOptions{nn::MatmulPrecision::kFloat32});
  ASSERT_TRUE(forced.ok()) << forced.status();
  EXPECT_EQ(dynamic_cast<const AutoencoderModel*>(forced->get())->inference_precision(), nn::MatmulPrecision::kFloat32);
  const AutoencoderExample& e = examples_->front();
  const Eigen::MatrixXd z_served = (*served)->Encode(*e.ops, e.Ytilde, e.xyz).value();
  const Eigen::MatrixXd z_float32 = (*forced)->Encode(*e.ops, e.Ytilde, e.xyz).value();
  if (expected == nn::MatmulPrecision::kBFloat16) {
    EXPECT_NE(z_served, z_float32);
    EXPECT_LT((z_served - z_float32).norm(), 0.05 * z_float32.norm());
  } else {
    EXPECT_EQ(z_served, z_float32);
  }

  // Manifests without the option are float32; a value that is no precision is refused, naming the field.
  ModelManifest manifest = (*loaded)->manifest;
  manifest.training_json = "";
  EXPECT_EQ(TrainedMatmulPrecision(manifest).value(), nn::MatmulPrecision::kFloat32);
  manifest.training_json = R"({"options": {"epochs": 1}})";
  EXPECT_EQ(TrainedMatmulPrecision(manifest).value(), nn::MatmulPrecision::kFloat32);
  for (const char* bad : {R"({"options": {"matmul_precision": "half"}})", R"({"options": {"matmul_precision": 16}})",
                          "[1, 2]"}) {
    manifest.training_json = bad;
    absl::StatusOr<nn::MatmulPrecision> refused = TrainedMatmulPrecision(manifest);
    ASSERT_FALSE(refused.ok()) << bad;
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(refused.status().message()), HasSubstr("training")) << bad;
  }
  StoredModel bad_stored = **loaded;
  bad_stored.manifest.training_json = R"({"options": {"matmul_precision": "half"}})";
  absl::StatusOr<std::shared_ptr<const LatentCodec>> refused = LoadLatentCodec(bad_stored);
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(std::string(refused.status().message()), HasSubstr("matmul_precision"));
  EXPECT_TRUE(LoadLatentCodec(bad_stored, CodecLoadOptions{nn::MatmulPrecision::kFloat32}).ok());  // not read when forced
  EXPECT_EQ(ServedArithmetic(bad_stored.manifest).status().code(), absl::StatusCode::kInvalidArgument);
  // A linear codec computes in double; a kind this build does not know cannot be served.
  ModelManifest other = (*loaded)->manifest;
  other.kind = "linear";
  EXPECT_EQ(ServedArithmetic(other).value(), "double");
  other.kind = "transformer";
  EXPECT_EQ(ServedArithmetic(other).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(CodecLoadPrecisionTest, ModelLeavesThePrecisionToEachModelAndOthersForceOne) {
  EXPECT_FALSE(ParseCodecLoadPrecision("model").value().matmul_precision.has_value());
  EXPECT_EQ(ParseCodecLoadPrecision("float32").value().matmul_precision, nn::MatmulPrecision::kFloat32);
  EXPECT_EQ(ParseCodecLoadPrecision("bfloat16").value().matmul_precision, nn::MatmulPrecision::kBFloat16);
  for (const char* bad : {"", "half", "Model", "float64"}) {
    absl::StatusOr<CodecLoadOptions> refused = ParseCodecLoadPrecision(bad);
    ASSERT_FALSE(refused.ok()) << bad;
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_THAT(std::string(refused.status().message()), HasSubstr("model, float32, bfloat16")) << bad;
  }
}

TEST_F(AutoencoderTest, ResumedTrainingRepeatsTheStraightRun) {
  testing::ScratchDir dir("autoencoder_resume");
  std::shared_ptr<AutoencoderModel> straight = Fresh();
  absl::StatusOr<TrainingReport> full = TrainAutoencoder(*straight, *examples_, FewEpochs(4));
  ASSERT_TRUE(full.ok()) << full.status();

  AutoencoderTrainingOptions first = FewEpochs(2);
  first.checkpoint_dir = dir.path();
  first.checkpoint_every = 1;
  std::shared_ptr<AutoencoderModel> part = Fresh();
  ASSERT_TRUE(TrainAutoencoder(*part, *examples_, first).ok());
  AutoencoderTrainingOptions second = FewEpochs(4);
  second.checkpoint_dir = dir.path();
  second.resume = true;
  std::shared_ptr<AutoencoderModel> resumed = Fresh();  // fresh weights: everything comes from the checkpoint
  absl::StatusOr<TrainingReport> rest = TrainAutoencoder(*resumed, *examples_, second);
  ASSERT_TRUE(rest.ok()) << rest.status();
  EXPECT_EQ(rest->resumed_from_epoch, 2);
  ASSERT_EQ(rest->epoch_losses.size(), 2u);
  EXPECT_NEAR(rest->epoch_losses[0], full->epoch_losses[2], 1e-4 * full->epoch_losses[2]);
  EXPECT_NEAR(rest->epoch_losses[1], full->epoch_losses[3], 1e-4 * full->epoch_losses[3]);
}

// Issue 24's correctness target: W ranks with a per-rank batch of b follow one process with a batch of W x b. Rank
// 1 starts from other weights (another seed), so the broadcast of rank 0's is part of what is checked; rotation
// augmentation is on, so each example's random angle must not depend on which rank draws it.
TEST_F(AutoencoderTest, TwoRanksWithBatchBFollowOneProcessWithBatchTwoB) {
  constexpr int kBatch = 2, kSteps = 20;
  const int64_t steps_per_epoch = distributed::StepsPerEpoch(examples_->size(), 2 * kBatch, 1);
  const int epochs = static_cast<int>((kSteps + steps_per_epoch - 1) / steps_per_epoch);
  AutoencoderTrainingOptions options = FewEpochs(epochs);
  options.augment_rotation_axis = 1;

  std::shared_ptr<AutoencoderModel> single = Fresh();
  AutoencoderTrainingOptions one_process = options;
  one_process.batch_size = 2 * kBatch;
  absl::StatusOr<TrainingReport> single_report = TrainAutoencoder(*single, *examples_, one_process);
  ASSERT_TRUE(single_report.ok()) << single_report.status();
  ASSERT_GE(epochs * steps_per_epoch, kSteps);

  std::vector<std::shared_ptr<AutoencoderModel>> ranks(2);
  std::vector<absl::StatusOr<TrainingReport>> reports(2, absl::UnknownError("not run"));
  for (int r = 0; r < 2; ++r) {
    AutoencoderConfig config = SmallConfig();
    if (r == 1) config.seed = 99;  // different initial weights: rank 0's must be broadcast
    ranks[r] = Fresh(config);
  }
  const std::vector<absl::Status> joined = testing::RunOnRanks(
      2,
      [&](const std::shared_ptr<distributed::DataParallelGroup>& group) {
        AutoencoderTrainingOptions per_rank = options;
        per_rank.batch_size = kBatch;
        per_rank.parallel = group;
        reports[group->rank()] = TrainAutoencoder(*ranks[group->rank()], *examples_, per_rank);
        return reports[group->rank()].status();
      },
      /*timeout=*/60);
  for (int r = 0; r < 2; ++r) ASSERT_TRUE(joined[r].ok()) << "rank " << r << ": " << joined[r];
  for (const auto& report : reports) ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(reports[0]->world_size, 2);
  EXPECT_EQ(reports[0]->items_per_step, 2 * kBatch);
  EXPECT_GT(reports[0]->communication_seconds, 0);
  ASSERT_EQ(reports[0]->epoch_losses.size(), single_report->epoch_losses.size());
  for (size_t e = 0; e < single_report->epoch_losses.size(); ++e) {
    EXPECT_NEAR(reports[0]->epoch_losses[e], single_report->epoch_losses[e], 1e-4 * single_report->epoch_losses[e]);
    EXPECT_DOUBLE_EQ(reports[0]->epoch_losses[e], reports[1]->epoch_losses[e]);  // every rank reports the step's loss
  }
  const std::vector<torch::Tensor> expected = single->impl().network->parameters();
  {
    const std::vector<torch::Tensor> p0 = ranks[0]->impl().network->parameters();
    const std::vector<torch::Tensor> p1 = ranks[1]->impl().network->parameters();
    double between = 0;
    auto named = ranks[0]->impl().network->named_parameters();
    for (size_t i = 0; i < p0.size(); ++i) {
      const double d = (p0[i] - p1[i]).abs().max().item<double>();
      if (d > 0) std::cerr << named[i].key() << " differs by " << d << "\n";
      between = std::max(between, d);
    }
    EXPECT_EQ(between, 0) << "the ranks' weights differ";
  }
  for (int r = 0; r < 2; ++r) {
    const std::vector<torch::Tensor> got = ranks[r]->impl().network->parameters();
    ASSERT_EQ(got.size(), expected.size());
    double worst = 0, scale = 0;
    for (size_t i = 0; i < got.size(); ++i) {
      worst = std::max(worst, (got[i] - expected[i]).abs().max().item<double>());
      scale = std::max(scale, expected[i].abs().max().item<double>());
    }
    EXPECT_LT(worst, 1e-4 * scale) << "rank " << r << ": largest weight difference " << worst << " (scale " << scale << ")";
  }
  // ... and the batch is a real batch: one process with batch 1 ends elsewhere.
  std::shared_ptr<AutoencoderModel> batch_one = Fresh();
  ASSERT_TRUE(TrainAutoencoder(*batch_one, *examples_, options).ok());
  double moved = 0;
  for (size_t i = 0; i < expected.size(); ++i) {
    moved = std::max(moved, (batch_one->impl().network->parameters()[i] - expected[i]).abs().max().item<double>());
  }
  EXPECT_GT(moved, 1e-3);
}

// A failure on rank 0 alone before the first step (its checkpoint directory cannot be created) stops rank 1 too,
// at once and naming rank 0's reason, instead of leaving it waiting for rank 0 until the timeout (60 s here).
TEST_F(AutoencoderTest, ACheckpointDirectoryRankZeroCannotCreateStopsBothRanks) {
  const std::string blocker = dir_->Sub("not-a-directory");
  std::ofstream(blocker) << "a file where the checkpoint directory's parent should be\n";
  AutoencoderTrainingOptions options = FewEpochs(1);
  options.checkpoint_dir = blocker + "/checkpoints";
  std::vector<absl::Status> trained(2);
  Stopwatch watch;
  const std::vector<absl::Status> results = testing::RunOnRanks(
      2,
      [&](const std::shared_ptr<distributed::DataParallelGroup>& group) {
        AutoencoderTrainingOptions per_rank = options;
        per_rank.parallel = group;
        trained[group->rank()] = TrainAutoencoder(*Fresh(), *examples_, per_rank).status();
        return trained[group->rank()];
      },
      /*timeout=*/60);
  EXPECT_LT(watch.Seconds(), 30) << "rank 1 waited for the timeout";
  EXPECT_TRUE(absl::IsInternal(trained[0])) << trained[0];
  EXPECT_THAT(trained[0].message(), HasSubstr("cannot create"));
  EXPECT_TRUE(absl::IsAborted(trained[1])) << trained[1];
  EXPECT_THAT(trained[1].message(), HasSubstr("rank 0 failed"));
  EXPECT_THAT(trained[1].message(), HasSubstr("cannot create"));
}

TEST_F(AutoencoderTest, BatchSizeIsChecked) {
  AutoencoderTrainingOptions o = FewEpochs(1);
  o.batch_size = 0;
  EXPECT_THAT(TrainingError(o), HasSubstr("batch_size"));
  o.batch_size = kMaxBatchSize + 1;
  EXPECT_THAT(TrainingError(o), HasSubstr("batch_size"));
}

TEST_F(AutoencoderTest, CancellationStopsAtTheNextStep) {
  std::shared_ptr<AutoencoderModel> model = Fresh();
  int calls = 0;
  absl::StatusOr<TrainingReport> report =
      TrainAutoencoder(*model, *examples_, FewEpochs(5), [&](const TrainingProgress& p) {
        ++calls;
        EXPECT_GT(p.total_steps, 0);
        return calls == 3 ? absl::CancelledError("stop") : absl::OkStatus();
      });
  EXPECT_TRUE(absl::IsCancelled(report.status())) << report.status();
  EXPECT_EQ(calls, 3);
}

TEST_F(AutoencoderTest, RefusesExamplesThatDoNotFitAndForeignWeights) {
  std::shared_ptr<AutoencoderModel> model = Fresh();
  std::vector<AutoencoderExample> bad = {examples_->front()};
  bad[0].target.conservativeResize(bad[0].target.rows() - 1, 3);
  absl::StatusOr<TrainingReport> report = TrainAutoencoder(*model, bad, FewEpochs(1));
  ASSERT_TRUE(absl::IsInvalidArgument(report.status())) << report.status();
  EXPECT_THAT(std::string(report.status().message()), HasSubstr("target"));
  EXPECT_TRUE(absl::IsInvalidArgument(TrainAutoencoder(*model, {}, FewEpochs(1)).status()));

  AutoencoderConfig wider = SmallConfig();
  wider.width = 48;
  const std::string before = model->SerializeWeights();
  absl::Status loaded = model->LoadWeights(Fresh(wider)->SerializeWeights());
  EXPECT_TRUE(absl::IsInvalidArgument(loaded)) << loaded;
  EXPECT_EQ(model->SerializeWeights(), before);

  const AutoencoderExample& e = examples_->front();
  EXPECT_TRUE(absl::IsInvalidArgument(model->Decode(0, Eigen::MatrixXd::Zero(3, 3)).status()));
  EXPECT_TRUE(absl::IsOutOfRange(model->Decode(99, Eigen::MatrixXd::Zero(10, 8)).status()));
  EXPECT_TRUE(absl::IsInvalidArgument(model->Encode(*e.ops, e.Ytilde, VertexMatrix::Zero(3, 3)).status()));
}

TEST(AutoencoderTrainingTest, RotationAxisNames) {
  EXPECT_EQ(*ParseRotationAxis(""), -1);
  EXPECT_EQ(*ParseRotationAxis("x"), 0);
  EXPECT_EQ(*ParseRotationAxis("y"), 1);
  EXPECT_EQ(*ParseRotationAxis("z"), 2);
  EXPECT_TRUE(absl::IsInvalidArgument(ParseRotationAxis("Y").status()));
  const absl::Status long_name = ParseRotationAxis(std::string(100000, 'w')).status();
  EXPECT_TRUE(absl::IsInvalidArgument(long_name));
  EXPECT_LT(long_name.message().size(), 100u);
}

TEST(AutoencoderConfigTest, JsonRoundTripAndChecks) {
  AutoencoderConfig c;
  c.pooling = PoolingKind::kGlobal;
  c.latent_features = 990;
  c.seed = 3;
  c.dropout = true;
  c.dropout_probability = 0.2;
  absl::StatusOr<AutoencoderConfig> back = ParseAutoencoderConfigJson(AutoencoderConfigJson(c));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->pooling, PoolingKind::kGlobal);
  EXPECT_EQ(back->latent_features, 990);
  EXPECT_EQ(back->seed, 3u);
  EXPECT_TRUE(back->dropout);
  EXPECT_DOUBLE_EQ(back->dropout_probability, 0.2);
  // Models written before the probability was an option used 0.5.
  absl::StatusOr<AutoencoderConfig> older = ParseAutoencoderConfigJson(R"({"dropout": true})");
  ASSERT_TRUE(older.ok()) << older.status();
  EXPECT_DOUBLE_EQ(older->dropout_probability, 0.5);
  EXPECT_FALSE(ParseAutoencoderConfigJson(R"({"dropout_probability": 1.0})").ok());
  EXPECT_FALSE(ParseAutoencoderConfigJson(R"({"dropout_probability": -0.5})").ok());
  EXPECT_FALSE(ParseAutoencoderConfigJson(R"({"dropout_probability": "0.5"})").ok());
  AutoencoderConfig carried;
  carried.xyz_in_code = true;
  absl::StatusOr<AutoencoderConfig> carried_back = ParseAutoencoderConfigJson(AutoencoderConfigJson(carried));
  ASSERT_TRUE(carried_back.ok()) << carried_back.status();
  EXPECT_TRUE(carried_back->xyz_in_code);
  EXPECT_FALSE(back->xyz_in_code);
  // Models written before the option existed learned all F features.
  EXPECT_FALSE(older->xyz_in_code);
  EXPECT_FALSE(ParseAutoencoderConfigJson(R"({"xyz_in_code": 1})").ok());
  const absl::Status too_few = ParseAutoencoderConfigJson(R"({"xyz_in_code": true, "latent_features": 3})").status();
  EXPECT_TRUE(absl::IsInvalidArgument(too_few));
  EXPECT_NE(std::string(too_few.message()).find("xyz_in_code"), std::string::npos) << too_few;
  EXPECT_TRUE(ParseAutoencoderConfigJson(R"({"xyz_in_code": true, "latent_features": 4})").ok());
  const absl::Status global = ParseAutoencoderConfigJson(R"({"xyz_in_code": true, "pooling": "global"})").status();
  EXPECT_TRUE(absl::IsInvalidArgument(global));
  EXPECT_NE(std::string(global.message()).find("spectral pooling"), std::string::npos) << global;
  EXPECT_FALSE(ParseAutoencoderConfigJson("[]").ok());
  EXPECT_FALSE(ParseAutoencoderConfigJson(R"({"width": 0})").ok());
  EXPECT_FALSE(ParseAutoencoderConfigJson(R"({"pooling": "max"})").ok());
  EXPECT_FALSE(ParseAutoencoderConfigJson(R"({"blocks": "4"})").ok());
  EXPECT_FALSE(ParseAutoencoderConfigJson(R"({"seed": -1})").ok());
  // Every field in range, the whole too large to hold.
  AutoencoderConfig huge;
  huge.width = 4096;
  huge.blocks = 64;
  const absl::Status too_big = CheckAutoencoderConfig(huge);
  EXPECT_TRUE(absl::IsInvalidArgument(too_big));
  EXPECT_NE(std::string(too_big.message()).find("parameters"), std::string::npos) << too_big;
  EXPECT_TRUE(CheckAutoencoderConfig(AutoencoderConfig{}).ok());
}

}  // namespace
}  // namespace meshae
