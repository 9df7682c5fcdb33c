#include "core/service/autoencoder_kind.h"

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/common/file_util.h"
#include "core/common/status_macros.h"
#include "core/model/autoencoder_examples.h"
#include "core/model/autoencoder_model.h"
#include "core/model/autoencoder_training.h"
#include "core/service/basis_stage.h"

namespace meshae {
namespace {

using Json = nlohmann::json;

// Weights files over this are refused before they are read (a 100M-parameter network is 400 MB).
constexpr int64_t kMaxWeightsBytes = int64_t{4} << 30;

Json TrainingOptionsJson(const AutoencoderTrainingOptions& o) {
  return {{"epochs", o.epochs},
          {"learning_rate", o.learning_rate},
          {"betas", {o.beta1, o.beta2}},
          {"lr_step_epochs", o.lr_step_epochs},
          {"lr_gamma", o.lr_gamma},
          {"distance_loss_weight", o.distance_loss_weight},
          {"distance_loss_max_vertices", o.distance_loss_max_vertices},
          {"distance_loss_form", nn::DistanceLossFormName(o.distance_loss_form)},
          {"loss_reduction", nn::LossReductionName(o.loss_reduction)},
          {"seed", o.seed},
          {"augment_rotation_axis", o.augment_rotation_axis},
          {"augment_scale", o.augment_scale},
          {"weight_average_decay", o.weight_average_decay},
          {"matmul_precision", std::string(nn::MatmulPrecisionName(o.matmul_precision))},
          {"batch_size", o.batch_size}};
}

}  // namespace

absl::StatusOr<TrainedModel> TrainAutoencoderKind(const KindTrainingInput& input) {
  const ModelTrainingSpec& spec = input.spec;
  MESHAE_ASSIGN_OR_RETURN(BasisStage stage, RunBasisStage(input, spec.autoencoder.k_eig));
  TrainedModel out;
  auto basis = std::make_shared<const SavedBasis>(stage.built.basis);
  MESHAE_ASSIGN_OR_RETURN(out.autoencoder, AutoencoderModel::Create(basis, spec.autoencoder));
  MESHAE_ASSIGN_OR_RETURN(std::vector<AutoencoderExample> examples,
                          BuildAutoencoderExamples(input.dataset, input.split.train, *basis, stage.build, input.cache,
                                                   BasisProgress(input.progress)));
  AutoencoderTrainingOptions training_options = spec.training;
  training_options.parallel = spec.parallel;
  MESHAE_ASSIGN_OR_RETURN(out.training, TrainAutoencoder(*out.autoencoder, examples, training_options,
                                                         TrainingStageProgress(input.progress)));
  const Json network = Json::parse(AutoencoderConfigJson(spec.autoencoder));  // kept: items() refers into it
  for (const auto& [key, value] : network.items()) stage.config[key] = value;
  stage.config["latent_rows"] = out.autoencoder->code_rows();
  stage.config["latent_cols"] = out.autoencoder->code_cols();
  stage.config["parameters"] = out.autoencoder->parameter_count();
  Json& training = stage.training;
  training["options"] = TrainingOptionsJson(spec.training);
  training["epoch_losses"] = out.training.epoch_losses;
  training["epochs_run"] = out.training.epochs_run;
  training["resumed_from_epoch"] = out.training.resumed_from_epoch;
  training["training_seconds"] = out.training.seconds;
  training["seconds_per_step"] = out.training.seconds_per_step;
  training["seconds"] = stage.built.report.seconds.total + out.training.seconds;
  training["world_size"] = out.training.world_size;  // data-parallel ranks (docs/design.md section 14)
  training["examples_per_step"] = out.training.items_per_step;
  if (out.training.world_size > 1) training["communication_seconds"] = out.training.communication_seconds;
  if (!out.training.epoch_losses.empty()) stage.metrics["final_training_loss"] = out.training.epoch_losses.back();
  out.basis = std::move(stage.built.basis);
  std::shared_ptr<AutoencoderModel> model = out.autoencoder;
  out.write_files = [model](const std::string& dir) -> absl::Status {
    return WriteFileAtomically(absl::StrCat(dir, "/", kAutoencoderWeightsFile), model->SerializeWeights());
  };
  out.manifest.config_json = stage.config.dump();
  out.manifest.training_json = training.dump();
  out.manifest.metrics_json = stage.metrics.dump();
  return out;
}

absl::StatusOr<std::shared_ptr<const LatentCodec>> LoadAutoencoderKind(const StoredModel& stored,
                                                                       const CodecLoadOptions& options) {
  absl::StatusOr<AutoencoderConfig> config = ParseAutoencoderConfigJson(stored.manifest.config_json);
  if (!config.ok()) return Annotate(config.status(), stored.directory);
  absl::StatusOr<std::shared_ptr<AutoencoderModel>> model = AutoencoderModel::Create(stored.basis, *config);
  if (!model.ok()) return Annotate(model.status(), stored.directory);
  const std::string path = absl::StrCat(stored.directory, "/", kAutoencoderWeightsFile);
  // Checked against the manifest again at this read: the file may have changed since the version was verified.
  absl::StatusOr<std::string> bytes = ReadListedModelFile(stored, kAutoencoderWeightsFile, kMaxWeightsBytes);
  if (!bytes.ok()) return Annotate(bytes.status(), path);
  if (absl::Status s = (*model)->LoadWeights(*bytes); !s.ok()) return Annotate(s, path);
  absl::StatusOr<nn::MatmulPrecision> precision = ServedMatmulPrecision(stored.manifest, options);
  if (!precision.ok()) return Annotate(precision.status(), stored.directory);
  (*model)->SetInferencePrecision(*precision);
  return std::shared_ptr<const LatentCodec>(*std::move(model));
}

absl::StatusOr<std::string> AutoencoderKindArithmetic(const ModelManifest& manifest,
                                                      const CodecLoadOptions& options) {
  MESHAE_ASSIGN_OR_RETURN(nn::MatmulPrecision precision, ServedMatmulPrecision(manifest, options));
  return std::string(nn::MatmulPrecisionName(precision));
}

}  // namespace meshae
