#include "server/proto_convert.h"

#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "core/mesh/draco_codec.h"
#include "core/mesh/primitives.h"
#include "core/nn/matmul_precision.h"
#include "core/service/model_kinds.h"
#include "wire/draco_wire.h"

namespace meshae::server {
namespace {

namespace pb = meshae::v1;

pb::LatentCode Code(int rows, int cols, int values) {
  pb::LatentCode code;
  code.set_model("m");
  code.set_model_version(3);
  code.set_rows(rows);
  code.set_cols(cols);
  for (int i = 0; i < values; ++i) code.add_values(static_cast<float>(i));
  return code;
}

TEST(ProtoConvertTest, CodeRoundTripIsRowMajor) {
  auto code = CodeFromProto(Code(2, 3, 6), 100);
  ASSERT_TRUE(code.ok()) << code.status();
  EXPECT_EQ(code->model, "m");
  EXPECT_EQ(code->model_version, 3);
  EXPECT_EQ(code->values(1, 0), 3.0);
  pb::LatentCode back;
  CodeToProto(*code, &back);
  EXPECT_EQ(back.SerializeAsString(), Code(2, 3, 6).SerializeAsString());
}

TEST(ProtoConvertTest, RefusesBadCodes) {
  EXPECT_EQ(CodeFromProto(Code(2, 3, 5), 100).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(CodeFromProto(Code(0, 3, 0), 100).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(CodeFromProto(Code(-1, -3, 3), 100).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(CodeFromProto(Code(20, 10, 200), 100).status().code(), absl::StatusCode::kInvalidArgument);
  // rows * cols overflowing int32 must not wrap around.
  EXPECT_EQ(CodeFromProto(Code(1 << 20, 1 << 12, 0), int64_t{1} << 40).status().code(),
            absl::StatusCode::kInvalidArgument);
  pb::LatentCode nan = Code(1, 2, 2);
  nan.set_values(1, std::numeric_limits<float>::quiet_NaN());
  auto status = CodeFromProto(nan, 100).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("row 0, col 1"), absl::string_view::npos) << status;
}

TEST(ProtoConvertTest, PositionBits) {
  pb::DracoOptions draco;
  EXPECT_EQ(*PositionBits(draco), 14);
  draco.set_position_bits(8);
  EXPECT_EQ(*PositionBits(draco), 8);
  draco.set_position_bits(24);
  EXPECT_EQ(*PositionBits(draco), 24);
  for (int bad : {-1, 1, 7, 25, 30, 1000}) {
    draco.set_position_bits(bad);
    EXPECT_EQ(PositionBits(draco).status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
}

TEST(ProtoConvertTest, MeshRoundTripAndCaps) {
  const TriMesh sphere = MakeIcosphere(2);
  auto bytes = wire::EncodeWireMesh(sphere, 14);
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  pb::Mesh mesh;
  mesh.set_draco(*bytes);
  ConvertOptions options;
  auto decoded = MeshFromProto(mesh, options);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_EQ(decoded->num_vertices(), sphere.num_vertices());
  EXPECT_EQ(decoded->mesh().F, sphere.F);  // sequential encoding keeps the order
  EXPECT_LT((decoded->mesh().V - sphere.V).cwiseAbs().maxCoeff(), DracoQuantizationErrorBound(sphere, 14));

  ConvertOptions small = options;
  small.ingest.validation.inspect.limits.max_vertices = sphere.num_vertices() - 1;
  EXPECT_FALSE(MeshFromProto(mesh, small).ok());
  ConvertOptions few_bytes = options;
  few_bytes.ingest.max_draco_bytes = 16;
  EXPECT_EQ(MeshFromProto(mesh, few_bytes).status().code(), absl::StatusCode::kResourceExhausted);

  pb::Mesh empty;
  auto status = MeshFromProto(empty, options, "source").status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(status.message(), "source is empty");
  pb::Mesh garbage;
  garbage.set_draco("DRACO-not-really-a-mesh");
  EXPECT_EQ(MeshFromProto(garbage, options).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ProtoConvertTest, Normalization) {
  SimilarityTransform t;
  t.center = Eigen::RowVector3d(1, 2, 3);
  t.scale = 0.5;
  pb::Normalization n;
  NormalizationToProto(t, &n);
  auto back = NormalizationFromProto(n);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->center, t.center);
  EXPECT_EQ(back->scale, 0.5);
  n.set_scale(0);
  EXPECT_EQ(NormalizationFromProto(n).status().code(), absl::StatusCode::kInvalidArgument);
  n.set_scale(1);
  n.set_center_y(std::numeric_limits<double>::infinity());
  EXPECT_EQ(NormalizationFromProto(n).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ProtoConvertTest, Operation) {
  OperationStatus status;
  status.id = "op-1";
  status.model_name = "m";
  status.state = OperationState::kFailed;
  status.error = absl::NotFoundError("no shape");
  pb::Operation op;
  OperationToProto(status, &op);
  EXPECT_EQ(op.state(), pb::Operation::FAILED);
  EXPECT_TRUE(op.done());
  EXPECT_EQ(op.error_code(), 5);
  EXPECT_EQ(op.error_message(), "no shape");
  EXPECT_EQ(op.eta_seconds(), -1);
  EXPECT_FALSE(op.has_result());

  status.state = OperationState::kSucceeded;
  status.error = absl::OkStatus();
  status.result_version = 4;
  op.Clear();
  OperationToProto(status, &op);
  EXPECT_EQ(op.result().name(), "m");
  EXPECT_EQ(op.result().version(), 4);
  EXPECT_EQ(op.error_code(), 0);

  status.state = OperationState::kInterrupted;
  status.error = absl::AbortedError("interrupted in stage training");
  status.resumptions = 2;
  op.Clear();
  OperationToProto(status, &op);
  EXPECT_EQ(op.state(), pb::Operation::INTERRUPTED);
  EXPECT_TRUE(op.done());
  EXPECT_EQ(op.error_code(), 10);  // ABORTED
  EXPECT_EQ(op.error_message(), "interrupted in stage training");
  EXPECT_EQ(op.resumptions(), 2);
  EXPECT_FALSE(op.has_result());
}

TEST(ProtoConvertTest, OperationCarriesTrainingProgress) {
  OperationStatus status;
  status.state = OperationState::kRunning;
  status.stage = "training";
  status.epoch = 3;
  status.epochs = 7;
  status.loss = 0.25;
  status.eta_seconds = 12;
  pb::Operation op;
  OperationToProto(status, &op);
  EXPECT_EQ(op.stage(), "training");
  EXPECT_EQ(op.epoch(), 3);
  EXPECT_EQ(op.epochs(), 7);
  EXPECT_EQ(op.loss(), 0.25);
  EXPECT_EQ(op.eta_seconds(), 12);
}

TEST(ProtoConvertTest, TrainRequestLeavesTheDefaultsToResolveTraining) {
  pb::TrainRequest request;
  auto plain = TrainingRequestFromProto(request);
  ASSERT_TRUE(plain.ok()) << plain.status();
  EXPECT_EQ(plain->kind, ModelKind::kLinear);
  EXPECT_FALSE(plain->k1.has_value());
  EXPECT_FALSE(plain->k2.has_value());
  EXPECT_FALSE(plain->maps.has_value());
  EXPECT_EQ(plain->detail, "none");
  EXPECT_FALSE(plain->learned_options_given);

  request.set_kind("autoencoder");
  request.mutable_autoencoder();  // present, every field at its default
  auto defaults = TrainingRequestFromProto(request);
  ASSERT_TRUE(defaults.ok()) << defaults.status();
  EXPECT_EQ(defaults->kind, ModelKind::kAutoencoder);
  EXPECT_TRUE(defaults->learned_options_given);
  EXPECT_FALSE(defaults->latent_features.has_value());  // the dataset's F
  EXPECT_FALSE(defaults->distance_loss_weight.has_value());  // 0 with ground truth, 10 otherwise
  const AutoencoderConfig dc;
  const AutoencoderTrainingOptions dt;
  EXPECT_EQ(defaults->network.width, dc.width);
  EXPECT_EQ(defaults->network.blocks, dc.blocks);
  EXPECT_EQ(defaults->network.k_eig, dc.k_eig);
  EXPECT_FALSE(defaults->network.dropout);
  EXPECT_DOUBLE_EQ(defaults->network.dropout_probability, dc.dropout_probability);
  EXPECT_FALSE(defaults->network.xyz_in_code);
  EXPECT_EQ(defaults->training.epochs, dt.epochs);
  EXPECT_DOUBLE_EQ(defaults->training.learning_rate, dt.learning_rate);
  EXPECT_EQ(defaults->training.lr_step_epochs, dt.lr_step_epochs);
  EXPECT_DOUBLE_EQ(defaults->training.lr_gamma, dt.lr_gamma);
  EXPECT_EQ(defaults->training.augment_rotation_axis, -1);
  EXPECT_EQ(defaults->training.augment_scale, 0);
  EXPECT_EQ(defaults->training.weight_average_decay, 0);
  EXPECT_EQ(defaults->training.matmul_precision, nn::MatmulPrecision::kFloat32);
}

TEST(ProtoConvertTest, TrainRequestCarriesEverySetField) {
  pb::TrainRequest request;
  request.set_kind("autoencoder");
  request.set_k1(20);
  request.set_k2(16);
  request.set_maps("axiomatic");
  pb::AutoencoderOptions& o = *request.mutable_autoencoder();
  o.set_pooling("global");
  o.set_latent_features(4);
  o.set_width(16);
  o.set_blocks(1);
  o.set_epochs(2);
  o.set_learning_rate(0.01);
  o.set_lr_step_epochs(3);
  o.set_lr_gamma(0.5);
  o.set_distance_loss_weight(0);  // explicitly 0, even without ground truth
  o.set_seed(9);
  o.set_dropout(true);
  o.set_k_eig(24);
  o.set_dropout_probability(0.25);
  o.set_augment_rotation_axis("z");
  o.set_augment_scale(0.15);
  o.set_weight_average_decay(0.999);
  o.set_matmul_precision("bfloat16");
  o.set_xyz_in_code(true);
  auto set = TrainingRequestFromProto(request);
  ASSERT_TRUE(set.ok()) << set.status();
  EXPECT_EQ(set->kind, ModelKind::kGlobalPooling);  // "autoencoder" with global pooling
  EXPECT_EQ(set->k1, 20);
  EXPECT_EQ(set->k2, 16);
  EXPECT_EQ(set->maps, PointMapSource::kAxiomatic);
  EXPECT_EQ(set->latent_features, 4);
  EXPECT_EQ(set->network.width, 16);
  EXPECT_EQ(set->network.blocks, 1);
  EXPECT_EQ(set->network.k_eig, 24);
  EXPECT_TRUE(set->network.dropout);
  EXPECT_TRUE(set->network.xyz_in_code);
  EXPECT_DOUBLE_EQ(set->network.dropout_probability, 0.25);
  EXPECT_EQ(set->network.seed, 9u);
  EXPECT_EQ(set->training.augment_rotation_axis, 2);
  EXPECT_DOUBLE_EQ(set->training.augment_scale, 0.15);
  EXPECT_DOUBLE_EQ(set->training.weight_average_decay, 0.999);
  EXPECT_EQ(set->training.matmul_precision, nn::MatmulPrecision::kBFloat16);
  EXPECT_EQ(set->training.epochs, 2);
  EXPECT_DOUBLE_EQ(set->training.learning_rate, 0.01);
  EXPECT_EQ(set->training.lr_step_epochs, 3);
  EXPECT_DOUBLE_EQ(set->training.lr_gamma, 0.5);
  EXPECT_EQ(set->distance_loss_weight, 0.0);
  EXPECT_EQ(set->training.seed, 9u);

  pb::TrainRequest named;
  named.set_kind("global-pooling");
  EXPECT_EQ(TrainingRequestFromProto(named).value().kind, ModelKind::kGlobalPooling);
  named.mutable_autoencoder()->set_pooling("spectral");
  EXPECT_EQ(TrainingRequestFromProto(named).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ProtoConvertTest, TrainRequestRefusalsNameTheField) {
  auto refused = [](const std::function<void(pb::TrainRequest&)>& change, const std::string& field) {
    pb::TrainRequest request;
    request.set_kind("autoencoder");
    change(request);
    const absl::Status s = TrainingRequestFromProto(request).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << field;
    EXPECT_NE(s.message().find(field), std::string::npos) << s;
  };
  auto option = [&](const std::function<void(pb::AutoencoderOptions&)>& change, const std::string& field) {
    refused([&](pb::TrainRequest& r) { change(*r.mutable_autoencoder()); }, field);
  };
  refused([](auto& r) { r.set_kind("transformer"); }, "model kind 'transformer'");
  refused([](auto& r) { r.set_k1(-5); }, "k1");
  refused([](auto& r) { r.set_maps("magic"); }, "maps");
  option([](auto& o) { o.set_pooling("average"); }, "autoencoder.pooling");
  option([](auto& o) { o.set_latent_features(-1); }, "autoencoder.latent_features");
  option([](auto& o) { o.set_width(-16); }, "autoencoder.width");
  option([](auto& o) { o.set_blocks(-1); }, "autoencoder.blocks");
  option([](auto& o) { o.set_epochs(-3); }, "autoencoder.epochs");
  option([](auto& o) { o.set_learning_rate(-1e-3); }, "autoencoder.learning_rate");
  option([](auto& o) { o.set_learning_rate(std::nan("")); }, "autoencoder.learning_rate");
  option([](auto& o) { o.set_lr_step_epochs(-1); }, "autoencoder.lr_step_epochs");
  option([](auto& o) { o.set_lr_gamma(-0.5); }, "autoencoder.lr_gamma");
  option([](auto& o) { o.set_distance_loss_weight(-1); }, "autoencoder.distance_loss_weight");
  option([](auto& o) { o.set_distance_loss_weight(std::numeric_limits<double>::infinity()); },
         "autoencoder.distance_loss_weight");
  option([](auto& o) { o.set_k_eig(-2); }, "autoencoder.k_eig");
  option([](auto& o) { o.set_dropout_probability(-0.1); }, "autoencoder.dropout_probability");
  option([](auto& o) { o.set_dropout_probability(std::nan("")); }, "autoencoder.dropout_probability");
  option([](auto& o) { o.set_augment_rotation_axis("w"); }, "autoencoder.augment_rotation_axis");
  option([](auto& o) { o.set_augment_rotation_axis("Y"); }, "autoencoder.augment_rotation_axis");
  option([](auto& o) { o.set_augment_scale(-0.1); }, "autoencoder.augment_scale");
  option([](auto& o) { o.set_augment_scale(std::nan("")); }, "autoencoder.augment_scale");
  option([](auto& o) { o.set_matmul_precision("float16"); }, "autoencoder.matmul_precision");
  option([](auto& o) { o.set_matmul_precision("BFLOAT16"); }, "autoencoder.matmul_precision");
  option([](auto& o) { o.set_weight_average_decay(-0.5); }, "autoencoder.weight_average_decay");
  option([](auto& o) { o.set_weight_average_decay(std::numeric_limits<double>::infinity()); },
         "autoencoder.weight_average_decay");
  // A hostile value is not echoed whole.
  pb::TrainRequest huge;
  huge.mutable_autoencoder()->set_augment_rotation_axis(std::string(1 << 20, 'q'));
  const absl::Status s = TrainingRequestFromProto(huge).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_LT(s.message().size(), 200u) << s.message().size();
  pb::TrainRequest huge_kind;
  huge_kind.set_kind(std::string(1 << 20, 'k'));
  EXPECT_LT(TrainingRequestFromProto(huge_kind).status().message().size(), 200u);
}

TEST(ProtoConvertTest, ModelInfoLatentShapeComesFromTheConfig) {
  StoredModel model;
  model.manifest.name = "m";
  model.manifest.version = 2;
  model.manifest.kind = "autoencoder";
  model.manifest.config_json = R"({"k2": 6, "latent_rows": 1, "latent_cols": 4, "pooling": "global"})";
  model.manifest.metrics_json = R"({"final_training_loss": 0.5})";
  pb::ModelInfo info;
  ModelInfoToProto(model, {1, 2}, "bfloat16", &info);
  EXPECT_EQ(info.kind(), "autoencoder");
  EXPECT_EQ(info.arithmetic(), "bfloat16");
  EXPECT_EQ(info.latent_rows(), 1);
  EXPECT_EQ(info.latent_cols(), 4);
  EXPECT_EQ(info.versions_size(), 2);
  EXPECT_EQ(info.metrics_json(), model.manifest.metrics_json);

  // An old linear manifest without the latent shape: k2 x 3 from the basis.
  auto basis = std::make_shared<SavedBasis>();
  basis->config.k2 = 10;
  model.basis = basis;
  model.manifest.kind = "linear";
  model.manifest.config_json = R"({"k1": 12, "k2": 10, "detail": "none"})";
  info.Clear();
  ModelInfoToProto(model, {2}, "double", &info);
  EXPECT_EQ(info.arithmetic(), "double");
  EXPECT_EQ(info.latent_rows(), 10);
  EXPECT_EQ(info.latent_cols(), 3);
}

}  // namespace
}  // namespace meshae::server
