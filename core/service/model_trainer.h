// One training pipeline for every model kind, used by `meshae-lab train` and by the server's Train jobs, so that
// a model trained offline and one trained through the service are made the same way. Both front ends first turn
// their request into a ModelTrainingSpec with ResolveTraining (core/service/training_request.h); TrainModel then
// runs the kind's stages (its `train` entry in core/service/model_kinds.h):
//   linear:                       basis (BuildLatentBasis) -> manifest;
//   autoencoder / global pooling: basis -> examples (operators with gradients, maps, targets) -> TrainAutoencoder
//                                 -> manifest + weights;
//   matcher:                      operators and WKS of the train shapes -> TrainMatcher -> manifest + weights.
// A kind built on a basis with maps "learned" and no matcher given (`train_matcher`) first trains one, as the
// matcher kind would, on the same train shapes (stages "matcher-operators", "matcher-training"), builds its basis
// on that matcher's maps and publishes one model that carries the matcher (EmbedMatcher): the unsupervised
// pipeline, from meshes with no correspondence to a served latent space (docs/design.md section 8).
// Serving a trained model needs none of this: core/service/codec_loader.h.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/model/autoencoder_model.h"
#include "core/model/autoencoder_training.h"
#include "core/model/basis_builder.h"
#include "core/model/matcher_config.h"
#include "core/service/model_kinds.h"
#include "core/spectral/operator_cache.h"
#include "core/store/model_store.h"

namespace meshae {

class LearnedMatcher;  // core/model/learned_matcher.h

// A resolved, validated training: what ResolveTraining returns. Every field is final (no "0 means default").
struct ModelTrainingSpec {
  ModelKind kind = ModelKind::kLinear;
  std::string detail = "none";     // kinds with a decoder detail (linear): "none" | "template"
  AutoencoderConfig autoencoder;   // learned kinds: the network (its pooling follows the kind)
  AutoencoderTrainingOptions training;
  MatcherConfig matcher;           // the matcher kind, or train_matcher: the network and its training
  MatcherTrainingOptions matcher_training;
  // Maps "learned" with no matcher in `build`: train one first (with `matcher` and `matcher_training`; its
  // checkpoints go to <training.checkpoint_dir>/matcher and resume with the autoencoder's).
  bool train_matcher = false;
  BasisBuildOptions build;         // k1, k2, maps, matching; its cache is replaced by the one passed in
  std::string dataset_label;       // what the manifest records as the dataset
  std::string split;               // the split whose train shapes the model learns from
  // Data-parallel training (docs/design.md section 14), the one place it is set: every stage takes it from here
  // (the operators, maps and examples split across the ranks, the trainers' gradient exchange); the stages'
  // own `parallel` fields are overwritten with it. Null: this process alone (the server's Train).
  std::shared_ptr<distributed::DataParallelGroup> parallel;
};

struct ModelTrainingProgress {
  // "operators", "maps", "basis" (the basis build), "examples", "training"; before them, when the pipeline trains
  // its matcher, "matcher-operators" and "matcher-training".
  std::string stage;
  int64_t step = 0;   // 1-based within the stage
  int64_t total = 0;
  std::string item;
  // The training stages only ("training", "matcher-training"; epochs > 0 there, 0 elsewhere):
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
  std::optional<SavedBasis> basis;                // kinds built on a basis; empty for a matcher
  const SavedBasis* basis_or_null() const { return basis ? &*basis : nullptr; }
  std::shared_ptr<AutoencoderModel> autoencoder;  // learned kinds; null otherwise
  std::shared_ptr<LearnedMatcher> matcher;        // the matcher kind
  TrainingReport training;                        // learned kinds
  // Writes the kind's files (an autoencoder's weights) into a version's staging directory; null when it has none.
  ModelStore::FileWriter write_files;
};

// A trainer's per-step progress as the pipeline's stage "training" (shared by the learned kinds' trainers).
TrainingProgressCallback TrainingStageProgress(const ModelTrainingCallback& progress);

// What a kind's `train` entry gets (core/service/model_kinds.h).
struct KindTrainingInput {
  const Dataset& dataset;
  const DatasetSplit& split;
  const ModelTrainingSpec& spec;
  OperatorCache& cache;
  const ModelTrainingCallback& progress;  // may be empty
};

// Trains `spec` (from ResolveTraining) on `dataset`. InvalidArgument for a split the dataset lacks; the errors of
// the stages otherwise (naming the shape or edge), and the callback's status when it stops the pipeline.
absl::StatusOr<TrainedModel> TrainModel(const Dataset& dataset, const ModelTrainingSpec& spec, OperatorCache& cache,
                                        const ModelTrainingCallback& progress = nullptr);

}  // namespace meshae
