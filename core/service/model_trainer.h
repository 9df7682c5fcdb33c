// One training pipeline for every model kind, used by `meshae-lab train` and by the server's Train jobs, so that
// a model trained offline and one trained through the service are made the same way:
//   linear:       basis (BuildLatentBasis) -> manifest;
//   autoencoder:  basis -> examples (operators with gradients, maps, targets) -> TrainAutoencoder -> manifest +
//                 weights. Global pooling is the autoencoder with AutoencoderConfig::pooling = kGlobal.
// And the way back: LoadLatentCodec turns any stored model into the LatentCodec that serves it.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/model/autoencoder_model.h"
#include "core/model/autoencoder_training.h"
#include "core/model/basis_builder.h"
#include "core/model/latent_codec.h"
#include "core/nn/matmul_precision.h"
#include "core/spectral/operator_cache.h"
#include "core/store/model_store.h"

namespace meshae {

inline constexpr char kLinearKind[] = "linear";
inline constexpr char kAutoencoderKind[] = "autoencoder";

struct ModelTrainingSpec {
  std::string kind = kLinearKind;  // "linear" | "autoencoder"
  std::string detail = "none";     // linear: the decoder variant ("none" | "template")
  AutoencoderConfig autoencoder;   // autoencoder: the network (pooling spectral | global)
  AutoencoderTrainingOptions training;
  BasisBuildOptions build;         // k1, k2, maps, matching; its cache is replaced by the one passed in
  std::string dataset_label;       // what the manifest records as the dataset
  std::string split;               // empty: the dataset's first split
};

struct ModelTrainingProgress {
  std::string stage;  // "operators", "maps", "basis" (the basis build), "examples", "training"
  int64_t step = 0;   // 1-based within the stage
  int64_t total = 0;
  std::string item;
  // Stage "training" only:
  int epoch = 0;
  int epochs = 0;
  double loss = -1;         // this step's loss
  double epoch_loss = -1;   // running mean over the epoch
  double eta_seconds = -1;  // of the stage, -1 unknown
};
// Called before every basis step and after every training step; a non-OK return stops the pipeline with it.
using ModelTrainingCallback = std::function<absl::Status(const ModelTrainingProgress&)>;

struct TrainedModel {
  ModelManifest manifest;  // kind, config, training and metrics filled; name/version left to the caller
  SavedBasis basis;
  std::shared_ptr<AutoencoderModel> autoencoder;  // null for a linear model
  TrainingReport training;                        // autoencoder only
  // Writes the kind's files (the weights) into a version's staging directory; null for a linear model.
  ModelStore::FileWriter FileWriter() const;
};

// InvalidArgument for an unknown kind or detail, a split without train shapes, bad autoencoder config or
// training options; the errors of the stages otherwise (naming the shape or edge), and the callback's status.
absl::StatusOr<TrainedModel> TrainModel(const Dataset& dataset, const ModelTrainingSpec& spec, OperatorCache& cache,
                                        const ModelTrainingCallback& progress = nullptr);

struct CodecLoadOptions {
  // The precision of an autoencoder's products. Unset: the one it was trained in (ServingMatmulPrecision), so that
  // a model is served as it scores best; set: this one for every model (e.g. to compare precisions).
  std::optional<nn::MatmulPrecision> matmul_precision;
};

// A "--matmul-precision" style choice: "model" (each model in the precision it was trained in) leaves the options
// unset; "float32" / "bfloat16" force that precision. InvalidArgument listing the choices otherwise.
absl::StatusOr<CodecLoadOptions> ParseCodecLoadPrecision(std::string_view choice);

// The precision a model trained in `training_precision` is served in when nothing forces one: the same, except
// bfloat16 on a CPU that only emulates it (slower than float32 there), which gets float32.
nn::MatmulPrecision ServingMatmulPrecision(nn::MatmulPrecision training_precision);

// The precision a stored model was trained in: its manifest's training options (float32 when they name none, as
// for linear codecs and models trained before the option existed). InvalidArgument naming the field when the
// manifest's value is not a precision.
absl::StatusOr<nn::MatmulPrecision> TrainedMatmulPrecision(const ModelManifest& manifest);

// The arithmetic LoadLatentCodec(stored, options) serves the model in, without loading it (what its codec's
// arithmetic() will say): "double" for a linear codec, the products' precision for an autoencoder.
// FailedPrecondition for an unknown kind; InvalidArgument for a bad recorded precision.
absl::StatusOr<std::string> ServedArithmetic(const ModelManifest& manifest, const CodecLoadOptions& options = {});

// The codec that serves `stored`: the linear codec (config "detail") or the autoencoder (config + weights.bin,
// its products in the precision `options` chooses). FailedPrecondition for an unknown kind; the errors of reading
// and loading the weights, naming the file; InvalidArgument for a bad recorded precision.
absl::StatusOr<std::shared_ptr<const LatentCodec>> LoadLatentCodec(const StoredModel& stored,
                                                                   const CodecLoadOptions& options = {});

}  // namespace meshae
