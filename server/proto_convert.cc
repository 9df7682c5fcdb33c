#include "server/proto_convert.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/nn/matmul_precision.h"
#include "core/nn/reconstruction_loss_options.h"
#include "core/service/model_kinds.h"
#include "wire/draco_wire.h"

namespace meshae::server {

namespace pb = meshae::v1;

absl::StatusOr<IngestedMesh> MeshFromProto(const pb::Mesh& mesh, const ConvertOptions& options,
                                           const std::string& what) {
  return IngestDraco(mesh.draco(), options.ingest, what);
}

absl::Status CheckModelRef(const pb::ModelRef& ref) {
  if (ref.name().empty()) return absl::InvalidArgumentError("model name is required");
  if (ref.version() < 0) return absl::InvalidArgumentError(absl::StrCat("model version ", ref.version(), " < 0"));
  return absl::OkStatus();
}

absl::StatusOr<int> PositionBits(const pb::DracoOptions& draco) {
  return wire::ResolvePositionBits(draco.position_bits());
}

absl::StatusOr<LatentCode> CodeFromProto(const pb::LatentCode& code, int64_t max_entries) {
  if (code.rows() <= 0 || code.cols() <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("code shape ", code.rows(), " x ", code.cols(), ": rows and cols must be positive"));
  }
  const int64_t entries = int64_t{code.rows()} * int64_t{code.cols()};
  if (entries > max_entries) {
    return absl::InvalidArgumentError(
        absl::StrCat("code of ", code.rows(), " x ", code.cols(), " entries is over the cap of ", max_entries));
  }
  if (entries != code.values_size()) {
    return absl::InvalidArgumentError(absl::StrCat("code shape ", code.rows(), " x ", code.cols(), " needs ",
                                                   entries, " values, got ", code.values_size()));
  }
  LatentCode out;
  out.model = code.model();
  out.model_version = code.model_version();
  out.values.resize(code.rows(), code.cols());
  for (int r = 0; r < code.rows(); ++r) {
    for (int c = 0; c < code.cols(); ++c) {
      const float v = code.values(r * code.cols() + c);
      if (!std::isfinite(v)) {
        return absl::InvalidArgumentError(absl::StrCat("code value at row ", r, ", col ", c, " is not finite"));
      }
      out.values(r, c) = v;
    }
  }
  return out;
}

void CodeToProto(const LatentCode& code, pb::LatentCode* out) {
  out->set_model(code.model);
  out->set_model_version(code.model_version);
  out->set_rows(static_cast<int32_t>(code.values.rows()));
  out->set_cols(static_cast<int32_t>(code.values.cols()));
  out->clear_values();
  out->mutable_values()->Reserve(static_cast<int>(code.values.size()));
  for (Eigen::Index r = 0; r < code.values.rows(); ++r) {
    for (Eigen::Index c = 0; c < code.values.cols(); ++c) out->add_values(static_cast<float>(code.values(r, c)));
  }
}

void NormalizationToProto(const SimilarityTransform& transform, pb::Normalization* out) {
  out->set_center_x(transform.center(0));
  out->set_center_y(transform.center(1));
  out->set_center_z(transform.center(2));
  out->set_scale(transform.scale);
}

absl::StatusOr<SimilarityTransform> NormalizationFromProto(const pb::Normalization& normalization,
                                                           const std::string& what) {
  SimilarityTransform t;
  t.center = Eigen::RowVector3d(normalization.center_x(), normalization.center_y(), normalization.center_z());
  if (!t.center.allFinite()) return absl::InvalidArgumentError(absl::StrCat(what, ": centre is not finite"));
  t.scale = normalization.scale();
  if (!std::isfinite(t.scale) || t.scale <= 0) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": scale ", t.scale, " must be finite and positive"));
  }
  return t;
}

void MatchQualityToProto(const MatchQuality& quality, pb::MatchQuality* out) {
  out->set_descriptor_residual(quality.descriptor_residual);
  out->set_orientation_residual(quality.orientation_residual);
  out->set_orthogonality_error(quality.orthogonality_error);
  out->set_score(quality.selection_score());
}

void TimingsToProto(const StageSeconds& seconds, double decode_input, double encode_output, pb::StageTimings* out) {
  out->set_decode_input(decode_input);
  out->set_operators(seconds.operators);
  out->set_match(seconds.match);
  out->set_model(seconds.model);
  out->set_encode_output(encode_output);
  out->set_total(seconds.total + decode_input + encode_output);
  out->set_operators_cached(seconds.operators_cached);
}

pb::Operation::State OperationStateToProto(OperationState state) {
  switch (state) {
    case OperationState::kPending: return pb::Operation::PENDING;
    case OperationState::kRunning: return pb::Operation::RUNNING;
    case OperationState::kSucceeded: return pb::Operation::SUCCEEDED;
    case OperationState::kFailed: return pb::Operation::FAILED;
    case OperationState::kCancelled: return pb::Operation::CANCELLED;
    case OperationState::kInterrupted: return pb::Operation::INTERRUPTED;
  }
  return pb::Operation::STATE_UNSPECIFIED;
}

namespace {

// 0: `fallback`; negative or not finite: InvalidArgument naming the field.
template <typename T>
absl::StatusOr<T> PositiveOrDefault(T value, T fallback, const char* field, const char* message = "autoencoder") {
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(value)) return absl::InvalidArgumentError(absl::StrCat(message, ".", field, " is not finite"));
  }
  if (value < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(message, ".", field, " = ", value, " is negative (0: the default, ", fallback, ")"));
  }
  return value == 0 ? fallback : value;
}

// The kind a request names: its kind string, and for "autoencoder" the pooling of its options.
absl::StatusOr<ModelKind> KindFromProto(const pb::TrainRequest& request) {
  MESHAE_ASSIGN_OR_RETURN(ModelKind kind, ParseModelKind(request.kind().empty() ? "linear" : request.kind()));
  const std::string& pooling = request.autoencoder().pooling();
  if (pooling.empty()) return kind;
  absl::StatusOr<PoolingKind> parsed = ParsePoolingKind(pooling);
  if (!parsed.ok()) return absl::InvalidArgumentError(absl::StrCat("autoencoder.pooling: ", parsed.status().message()));
  if (kind == ModelKind::kAutoencoder && *parsed == PoolingKind::kGlobal) return ModelKind::kGlobalPooling;
  if (kind == ModelKind::kGlobalPooling && *parsed == PoolingKind::kSpectral) {
    return absl::InvalidArgumentError("autoencoder.pooling 'spectral' contradicts kind 'global-pooling'");
  }
  return kind;
}

// The network's fields of TrainRequest.autoencoder.
absl::Status NetworkFromProto(const pb::AutoencoderOptions& options, TrainingRequest& r) {
  AutoencoderConfig& c = r.network;
  const AutoencoderConfig dc;
  MESHAE_ASSIGN_OR_RETURN(const int features, PositiveOrDefault(options.latent_features(), 0, "latent_features"));
  if (features > 0) r.latent_features = features;
  MESHAE_ASSIGN_OR_RETURN(c.width, PositiveOrDefault(options.width(), dc.width, "width"));
  MESHAE_ASSIGN_OR_RETURN(c.blocks, PositiveOrDefault(options.blocks(), dc.blocks, "blocks"));
  MESHAE_ASSIGN_OR_RETURN(c.k_eig, PositiveOrDefault(options.k_eig(), dc.k_eig, "k_eig"));
  c.dropout = options.dropout();
  c.xyz_in_code = options.xyz_in_code();
  MESHAE_ASSIGN_OR_RETURN(c.dropout_probability, PositiveOrDefault(options.dropout_probability(),
                                                                   dc.dropout_probability, "dropout_probability"));
  c.seed = options.seed();
  return absl::OkStatus();
}

// The training fields of TrainRequest.autoencoder.
absl::Status TrainingFromProto(const pb::AutoencoderOptions& options, TrainingRequest& r) {
  AutoencoderTrainingOptions& t = r.training;
  const AutoencoderTrainingOptions dt;
  MESHAE_ASSIGN_OR_RETURN(t.epochs, PositiveOrDefault(options.epochs(), dt.epochs, "epochs"));
  MESHAE_ASSIGN_OR_RETURN(t.learning_rate,
                          PositiveOrDefault(options.learning_rate(), dt.learning_rate, "learning_rate"));
  MESHAE_ASSIGN_OR_RETURN(t.lr_step_epochs,
                          PositiveOrDefault(options.lr_step_epochs(), dt.lr_step_epochs, "lr_step_epochs"));
  MESHAE_ASSIGN_OR_RETURN(t.lr_gamma, PositiveOrDefault(options.lr_gamma(), dt.lr_gamma, "lr_gamma"));
  if (options.has_distance_loss_weight()) {
    MESHAE_ASSIGN_OR_RETURN(const double w, PositiveOrDefault(options.distance_loss_weight(), 0.0,
                                                              "distance_loss_weight"));
    r.distance_loss_weight = w;
  }
  if (!options.distance_loss_form().empty()) {
    absl::StatusOr<nn::DistanceLossForm> form = nn::ParseDistanceLossForm(options.distance_loss_form());
    if (!form.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("autoencoder.distance_loss_form: ", form.status().message()));
    }
    t.distance_loss_form = *form;
  }
  if (!options.loss_reduction().empty()) {
    absl::StatusOr<nn::LossReduction> reduction = nn::ParseLossReduction(options.loss_reduction());
    if (!reduction.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("autoencoder.loss_reduction: ", reduction.status().message()));
    }
    t.loss_reduction = *reduction;
  }
  absl::StatusOr<int> axis = ParseRotationAxis(options.augment_rotation_axis());
  if (!axis.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("autoencoder.augment_rotation_axis: ", axis.status().message()));
  }
  t.augment_rotation_axis = *axis;
  MESHAE_ASSIGN_OR_RETURN(t.augment_scale, PositiveOrDefault(options.augment_scale(), 0.0, "augment_scale"));
  MESHAE_ASSIGN_OR_RETURN(t.weight_average_decay,
                          PositiveOrDefault(options.weight_average_decay(), 0.0, "weight_average_decay"));
  if (!options.matmul_precision().empty()) {
    absl::StatusOr<nn::MatmulPrecision> precision = nn::ParseMatmulPrecision(options.matmul_precision());
    if (!precision.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("autoencoder.matmul_precision: ", precision.status().message()));
    }
    t.matmul_precision = *precision;
  }
  t.seed = options.seed();
  return absl::OkStatus();
}

// TrainRequest.matcher.
absl::Status MatcherFromProto(const pb::MatcherOptions& options, TrainingRequest& r) {
  MatcherConfig& c = r.matcher;
  const MatcherConfig dc;
  MESHAE_ASSIGN_OR_RETURN(c.k, PositiveOrDefault(options.k(), dc.k, "k", "matcher"));
  MESHAE_ASSIGN_OR_RETURN(c.width, PositiveOrDefault(options.width(), dc.width, "width", "matcher"));
  MESHAE_ASSIGN_OR_RETURN(c.blocks, PositiveOrDefault(options.blocks(), dc.blocks, "blocks", "matcher"));
  MESHAE_ASSIGN_OR_RETURN(c.features, PositiveOrDefault(options.features(), dc.features, "features", "matcher"));
  MESHAE_ASSIGN_OR_RETURN(c.mu, PositiveOrDefault(options.mu(), dc.mu, "mu", "matcher"));
  MESHAE_ASSIGN_OR_RETURN(c.dropout_probability, PositiveOrDefault(options.dropout_probability(),
                                                                   dc.dropout_probability, "dropout_probability", "matcher"));
  c.seed = options.seed();
  if (options.input() == "xyz") {
    c.input = MatcherInput::kXyz;
  } else if (!options.input().empty() && options.input() != "wks") {
    return absl::InvalidArgumentError("matcher.input: expected \"wks\", \"xyz\" or empty");
  }
  MatcherTrainingOptions& t = r.matcher_training;
  absl::StatusOr<int> axis = ParseRotationAxis(options.augment_rotation_axis());
  if (!axis.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("matcher.augment_rotation_axis: ", axis.status().message()));
  }
  t.augment_rotation_axis = *axis;
  const MatcherTrainingOptions dt;
  MESHAE_ASSIGN_OR_RETURN(t.epochs, PositiveOrDefault(options.epochs(), dt.epochs, "epochs", "matcher"));
  MESHAE_ASSIGN_OR_RETURN(t.shapes_per_step,
                          PositiveOrDefault(options.shapes_per_step(), dt.shapes_per_step, "shapes_per_step", "matcher"));
  MESHAE_ASSIGN_OR_RETURN(t.learning_rate,
                          PositiveOrDefault(options.learning_rate(), dt.learning_rate, "learning_rate", "matcher"));
  MESHAE_ASSIGN_OR_RETURN(t.lr_step_epochs,
                          PositiveOrDefault(options.lr_step_epochs(), dt.lr_step_epochs, "lr_step_epochs", "matcher"));
  MESHAE_ASSIGN_OR_RETURN(t.lr_gamma, PositiveOrDefault(options.lr_gamma(), dt.lr_gamma, "lr_gamma", "matcher"));
  MESHAE_ASSIGN_OR_RETURN(t.loss.coupling_weight,
                          PositiveOrDefault(options.coupling_weight(), 0.0, "coupling_weight", "matcher"));
  t.seed = options.seed();
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<TrainingRequest> TrainingRequestFromProto(const pb::TrainRequest& request) {
  TrainingRequest r;
  MESHAE_ASSIGN_OR_RETURN(r.kind, KindFromProto(request));
  if (request.k1() < 0 || request.k2() < 0) {
    return absl::InvalidArgumentError(absl::StrCat("k1 = ", request.k1(), ", k2 = ", request.k2(), " < 0"));
  }
  if (request.k1() > 0) r.k1 = request.k1();
  if (request.k2() > 0) r.k2 = request.k2();
  if (!request.maps().empty()) {
    absl::StatusOr<PointMapSource> maps = ParsePointMapSource(request.maps());
    if (!maps.ok()) return Annotate(maps.status(), "maps");
    r.maps = *maps;
  }
  r.detail = request.detail().empty() ? "none" : request.detail();
  if (request.has_autoencoder()) {
    r.learned_options_given = true;
    MESHAE_RETURN_IF_ERROR(NetworkFromProto(request.autoencoder(), r));
    MESHAE_RETURN_IF_ERROR(TrainingFromProto(request.autoencoder(), r));
  }
  if (!request.matcher_model().empty() && !(r.maps && *r.maps == PointMapSource::kLearned)) {
    return absl::InvalidArgumentError("matcher_model applies to maps \"learned\" only");
  }
  if (!request.matcher_model().empty() && request.has_matcher()) {
    return absl::InvalidArgumentError(
        "matcher options train a new matcher, matcher_model reuses one: set one of them, not both");
  }
  if (request.has_matcher()) {
    r.matcher_options_given = true;
    MESHAE_RETURN_IF_ERROR(MatcherFromProto(request.matcher(), r));
  }
  return r;
}

absl::Status CheckResumeRequest(const pb::TrainRequest& request) {
  MESHAE_RETURN_IF_ERROR(Annotate(OperationRecords::CheckId(request.resume_operation()), "resume_operation"));
  if (!request.name().empty()) MESHAE_RETURN_IF_ERROR(CheckModelName(request.name()));
  const std::string set = request.data_case() != pb::TrainRequest::DATA_NOT_SET ? "data"
                          : !request.kind().empty()                           ? "kind"
                          : !request.maps().empty()                           ? "maps"
                          : request.k1() != 0                                 ? "k1"
                          : request.k2() != 0                                 ? "k2"
                          : !request.split().empty()                          ? "split"
                          : !request.detail().empty()                         ? "detail"
                          : request.has_autoencoder()                         ? "autoencoder"
                          : request.has_matcher()                             ? "matcher"
                                                                              : "";
  if (!set.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("resume_operation: leave ", set,
                                                   " unset; the interrupted operation's own request is resumed"));
  }
  return absl::OkStatus();
}

void OperationToProto(const OperationStatus& status, pb::Operation* out) {
  out->set_id(status.id);
  out->set_state(OperationStateToProto(status.state));
  out->set_done(status.done());
  out->set_stage(status.stage);
  out->set_step(status.step);
  out->set_total_steps(status.total_steps);
  out->set_loss(status.loss);
  out->set_eta_seconds(status.eta_seconds < 0 || !std::isfinite(status.eta_seconds) ? -1.0 : status.eta_seconds);
  out->set_elapsed_seconds(status.elapsed_seconds);
  if (status.state == OperationState::kFailed || status.state == OperationState::kCancelled ||
      status.state == OperationState::kInterrupted) {
    // A cancelled job may carry an OK error; report CANCELLED then.
    const absl::StatusCode code = status.error.ok() && status.state == OperationState::kCancelled
                                      ? absl::StatusCode::kCancelled
                                      : status.error.code();
    out->set_error_code(static_cast<int32_t>(code));
    out->set_error_message(std::string(status.error.message()));
  }
  if (status.state == OperationState::kSucceeded) {
    out->mutable_result()->set_name(status.model_name);
    out->mutable_result()->set_version(status.result_version);
  }
  out->set_model_name(status.model_name);
  out->set_created_utc(status.created_utc);
  out->set_epoch(status.epoch);
  out->set_epochs(status.epochs);
  out->set_resumptions(status.resumptions);
}

void ModelInfoToProto(const StoredModel& model, const std::vector<int64_t>& versions, std::string_view arithmetic,
                      pb::ModelInfo* out) {
  const ModelManifest& m = model.manifest;
  out->set_name(m.name);
  out->set_version(m.version);
  out->clear_versions();
  for (int64_t v : versions) out->add_versions(v);
  out->set_kind(m.kind);
  // What the codec produces, as the trainer recorded it (LoadLatentCodec's code_rows / code_cols).
  const nlohmann::json config = nlohmann::json::parse(m.config_json, nullptr, /*allow_exceptions=*/false);
  auto config_int = [&](const char* key) -> int {
    if (!config.is_object() || !config.contains(key) || !config[key].is_number_integer()) return 0;
    return config[key].get<int>();
  };
  int rows = config_int("latent_rows");
  int cols = config_int("latent_cols");
  if (model.basis && StoredModelKind(m).value_or(ModelKind::kAutoencoder) == ModelKind::kLinear) {
    if (rows <= 0) rows = model.basis->config.k2;
    if (cols <= 0) cols = 3;
  }
  out->set_latent_rows(std::max(rows, 0));
  out->set_latent_cols(std::max(cols, 0));
  if (model.basis) {
    for (const BasisTemplate& t : model.basis->templates) {
      pb::TemplateInfo* info = out->add_templates();
      info->set_category(t.category);
      info->set_shape_name(t.shape_name);
      info->set_vertices(t.mesh.num_vertices());
      info->set_faces(t.mesh.num_faces());
    }
  }
  out->set_config_json(m.config_json);
  out->set_training_json(m.training_json);
  out->set_metrics_json(m.metrics_json);
  out->set_created_utc(m.created_utc);
  out->set_arithmetic(std::string(arithmetic));
}

}  // namespace meshae::server
