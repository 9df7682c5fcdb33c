#include "core/service/model_trainer.h"

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/common/file_util.h"
#include "core/common/status_macros.h"
#include "core/common/utc_time.h"
#include "core/model/autoencoder_examples.h"
#include "core/model/linear_codec_model.h"

namespace meshae {
namespace {

using Json = nlohmann::json;

absl::StatusOr<CodecDetail> ParseDetail(const std::string& detail) {
  if (detail == "none") return CodecDetail::kNone;
  if (detail == "template") return CodecDetail::kTemplate;
  return absl::InvalidArgumentError(absl::StrCat("unknown decoder detail '", detail, "' (none or template)"));
}

Json TrainingOptionsJson(const AutoencoderTrainingOptions& o) {
  return {{"epochs", o.epochs},
          {"learning_rate", o.learning_rate},
          {"betas", {o.beta1, o.beta2}},
          {"lr_step_epochs", o.lr_step_epochs},
          {"lr_gamma", o.lr_gamma},
          {"distance_loss_weight", o.distance_loss_weight},
          {"distance_loss_max_vertices", o.distance_loss_max_vertices},
          {"seed", o.seed},
          {"augment_rotation_axis", o.augment_rotation_axis},
          {"augment_scale", o.augment_scale},
          {"weight_average_decay", o.weight_average_decay},
          {"matmul_precision", std::string(nn::MatmulPrecisionName(o.matmul_precision))},
          {"batch_size", 1}};
}

}  // namespace

ModelStore::FileWriter TrainedModel::FileWriter() const {
  if (autoencoder == nullptr) return nullptr;
  std::shared_ptr<AutoencoderModel> model = autoencoder;
  return [model](const std::string& dir) -> absl::Status {
    return WriteFileAtomically(absl::StrCat(dir, "/", kAutoencoderWeightsFile), model->SerializeWeights());
  };
}

absl::StatusOr<TrainedModel> TrainModel(const Dataset& dataset, const ModelTrainingSpec& spec, OperatorCache& cache,
                                        const ModelTrainingCallback& progress) {
  const bool autoencoder = spec.kind == kAutoencoderKind;
  if (!autoencoder && spec.kind != kLinearKind) {
    return absl::InvalidArgumentError(absl::StrCat("unknown model kind '", spec.kind, "' (linear or autoencoder)"));
  }
  if (!autoencoder) MESHAE_RETURN_IF_ERROR(ParseDetail(spec.detail).status());
  if (autoencoder) MESHAE_RETURN_IF_ERROR(CheckAutoencoderConfig(spec.autoencoder));
  if (dataset.splits.empty()) return absl::InvalidArgumentError("the dataset has no splits");
  const std::string split_name = spec.split.empty() ? dataset.splits.front().name : spec.split;
  MESHAE_ASSIGN_OR_RETURN(const DatasetSplit* split, dataset.Split(split_name));
  if (split->train.empty()) return absl::InvalidArgumentError(absl::StrCat("split '", split_name, "' has no train shapes"));

  BasisBuildOptions build = spec.build;
  build.cache = &cache;
  if (autoencoder) build.template_k_eig = std::max(build.template_k_eig, spec.autoencoder.k_eig);
  const BasisBuildProgressCallback basis_progress = [&](const BasisBuildProgress& p) -> absl::Status {
    if (!progress) return absl::OkStatus();
    ModelTrainingProgress m;
    m.stage = p.stage;
    m.step = p.step;
    m.total = p.total;
    m.item = p.item;
    return progress(m);
  };
  MESHAE_ASSIGN_OR_RETURN(BuiltBasis built, BuildLatentBasis(dataset, split->train, build, basis_progress));
  built.basis.config.split = split_name;
  built.basis.config.dataset = spec.dataset_label;

  TrainedModel out;
  Json config = {{"k1", build.k1},
                 {"k2", build.k2},
                 {"maps", PointMapSourceName(build.maps)},
                 {"category_aligned", build.align_categories}};
  Json metrics = {{"consistency_error", built.report.consistency_error},
                  {"clb_constraint_error", built.report.clb_constraint_error}};
  Json training = {{"dataset", spec.dataset_label},
                   {"split", split_name},
                   {"shapes", built.report.shape_names.size()},
                   {"edges", built.report.edges},
                   {"basis_seconds", built.report.seconds.total}};
  Json categories = Json::array();
  for (const BasisTemplate& t : built.basis.templates) categories.push_back(t.category);
  training["categories"] = categories;

  if (!autoencoder) {
    config["detail"] = spec.detail;
    config["latent_rows"] = build.k2;
    config["latent_cols"] = 3;
    training["seconds"] = built.report.seconds.total;
  } else {
    auto basis = std::make_shared<const SavedBasis>(built.basis);
    MESHAE_ASSIGN_OR_RETURN(out.autoencoder, AutoencoderModel::Create(basis, spec.autoencoder));
    MESHAE_ASSIGN_OR_RETURN(std::vector<AutoencoderExample> examples,
                            BuildAutoencoderExamples(dataset, split->train, *basis, build, cache, basis_progress));
    const TrainingProgressCallback train_progress = [&](const TrainingProgress& p) -> absl::Status {
      if (!progress) return absl::OkStatus();
      ModelTrainingProgress m;
      m.stage = "training";
      m.step = p.step;
      m.total = p.total_steps;
      m.epoch = p.epoch;
      m.epochs = p.epochs;
      m.loss = p.loss;
      m.epoch_loss = p.epoch_loss;
      m.eta_seconds = p.eta_seconds;
      return progress(m);
    };
    MESHAE_ASSIGN_OR_RETURN(out.training, TrainAutoencoder(*out.autoencoder, examples, spec.training, train_progress));
    const Json network = Json::parse(AutoencoderConfigJson(spec.autoencoder));
    for (const auto& [key, value] : network.items()) config[key] = value;
    config["latent_rows"] = out.autoencoder->code_rows();
    config["latent_cols"] = out.autoencoder->code_cols();
    config["parameters"] = out.autoencoder->parameter_count();
    training["options"] = TrainingOptionsJson(spec.training);
    training["epoch_losses"] = out.training.epoch_losses;
    training["epochs_run"] = out.training.epochs_run;
    training["resumed_from_epoch"] = out.training.resumed_from_epoch;
    training["training_seconds"] = out.training.seconds;
    training["seconds_per_step"] = out.training.seconds_per_step;
    training["seconds"] = built.report.seconds.total + out.training.seconds;
    if (!out.training.epoch_losses.empty()) metrics["final_training_loss"] = out.training.epoch_losses.back();
  }
  out.basis = std::move(built.basis);
  out.manifest.kind = spec.kind;
  out.manifest.created_utc = UtcTimestamp();
  out.manifest.config_json = config.dump();
  out.manifest.training_json = training.dump();
  out.manifest.metrics_json = metrics.dump();
  return out;
}

absl::StatusOr<CodecLoadOptions> ParseCodecLoadPrecision(std::string_view choice) {
  CodecLoadOptions options;
  if (choice == "model") return options;
  absl::StatusOr<nn::MatmulPrecision> forced = nn::ParseMatmulPrecision(choice);
  if (!forced.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("precision '", std::string(choice),
                                                   "' is none of model, float32, bfloat16"));
  }
  options.matmul_precision = *forced;
  return options;
}

nn::MatmulPrecision ServingMatmulPrecision(nn::MatmulPrecision training_precision) {
  if (training_precision == nn::MatmulPrecision::kBFloat16 && !nn::CpuHasNativeBFloat16()) {
    return nn::MatmulPrecision::kFloat32;
  }
  return training_precision;
}

absl::StatusOr<nn::MatmulPrecision> TrainedMatmulPrecision(const ModelManifest& manifest) {
  if (manifest.training_json.empty()) return nn::MatmulPrecision::kFloat32;
  const Json training = Json::parse(manifest.training_json, nullptr, /*allow_exceptions=*/false);
  if (training.is_discarded() || !training.is_object()) {
    return absl::InvalidArgumentError("manifest training is not a JSON object");
  }
  const auto options = training.find("options");
  if (options == training.end() || !options->is_object()) return nn::MatmulPrecision::kFloat32;
  const auto precision = options->find("matmul_precision");
  if (precision == options->end()) return nn::MatmulPrecision::kFloat32;
  if (!precision->is_string()) {
    return absl::InvalidArgumentError("manifest training.options.matmul_precision must be a string");
  }
  absl::StatusOr<nn::MatmulPrecision> parsed = nn::ParseMatmulPrecision(precision->get<std::string>());
  if (!parsed.ok()) return Annotate(parsed.status(), "manifest training.options.matmul_precision");
  return *parsed;
}

namespace {

// The precision an autoencoder with this manifest is served in under `options`.
absl::StatusOr<nn::MatmulPrecision> ServedMatmulPrecision(const ModelManifest& manifest,
                                                          const CodecLoadOptions& options) {
  if (options.matmul_precision) return *options.matmul_precision;
  MESHAE_ASSIGN_OR_RETURN(nn::MatmulPrecision trained, TrainedMatmulPrecision(manifest));
  return ServingMatmulPrecision(trained);
}

absl::Status UnservableKind(const ModelManifest& manifest) {
  return absl::FailedPreconditionError(absl::StrCat("model ", manifest.name, " version ", manifest.version,
                                                    " is of kind '", manifest.kind,
                                                    "', which this server cannot serve"));
}

}  // namespace

absl::StatusOr<std::string> ServedArithmetic(const ModelManifest& manifest, const CodecLoadOptions& options) {
  if (manifest.kind == kLinearKind) return std::string("double");
  if (manifest.kind != kAutoencoderKind) return UnservableKind(manifest);
  MESHAE_ASSIGN_OR_RETURN(nn::MatmulPrecision precision, ServedMatmulPrecision(manifest, options));
  return std::string(nn::MatmulPrecisionName(precision));
}

absl::StatusOr<std::shared_ptr<const LatentCodec>> LoadLatentCodec(const StoredModel& stored,
                                                                   const CodecLoadOptions& options) {
  const Json config = Json::parse(stored.manifest.config_json, nullptr, /*allow_exceptions=*/false);
  if (config.is_discarded() || !config.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(stored.directory, ": manifest config is not a JSON object"));
  }
  if (stored.manifest.kind == kLinearKind) {
    const Json detail = config.value("detail", Json("none"));
    if (!detail.is_string()) return absl::InvalidArgumentError(absl::StrCat(stored.directory, ": config detail must be a string"));
    absl::StatusOr<CodecDetail> d = ParseDetail(detail.get<std::string>());
    if (!d.ok()) return Annotate(d.status(), stored.directory);
    MESHAE_ASSIGN_OR_RETURN(LinearCodecModel codec, LinearCodecModel::Create(stored.basis, *d));
    return std::shared_ptr<const LatentCodec>(std::make_shared<const LinearCodecModel>(std::move(codec)));
  }
  if (stored.manifest.kind == kAutoencoderKind) {
    absl::StatusOr<AutoencoderConfig> ae = ParseAutoencoderConfigJson(stored.manifest.config_json);
    if (!ae.ok()) return Annotate(ae.status(), stored.directory);
    absl::StatusOr<std::shared_ptr<AutoencoderModel>> model = AutoencoderModel::Create(stored.basis, *ae);
    if (!model.ok()) return Annotate(model.status(), stored.directory);
    const std::string path = absl::StrCat(stored.directory, "/", kAutoencoderWeightsFile);
    absl::StatusOr<std::string> bytes = ReadFileToString(path, int64_t{4} << 30);
    if (!bytes.ok()) return Annotate(bytes.status(), path);
    if (absl::Status s = (*model)->LoadWeights(*bytes); !s.ok()) return Annotate(s, path);
    absl::StatusOr<nn::MatmulPrecision> precision = ServedMatmulPrecision(stored.manifest, options);
    if (!precision.ok()) return Annotate(precision.status(), stored.directory);
    (*model)->SetInferencePrecision(*precision);
    return std::shared_ptr<const LatentCodec>(*std::move(model));
  }
  return UnservableKind(stored.manifest);
}

}  // namespace meshae
