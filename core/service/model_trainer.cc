#include "core/service/model_trainer.h"

#include <optional>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/common/utc_time.h"
#include "core/service/matcher_kind.h"

namespace meshae {

TrainingProgressCallback TrainingStageProgress(const ModelTrainingCallback& progress) {
  return [progress](const TrainingProgress& p) -> absl::Status {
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
}

namespace {

// The matcher stage of a training with `train_matcher`: the matcher kind's training on the same split, its
// stages renamed, its checkpoints beside the model's.
absl::StatusOr<TrainedModel> TrainMatcherStage(const Dataset& dataset, const DatasetSplit& split,
                                               const ModelTrainingSpec& spec, OperatorCache& cache,
                                               const ModelTrainingCallback& progress) {
  ModelTrainingSpec matcher_spec = spec;
  matcher_spec.kind = ModelKind::kMatcher;
  matcher_spec.train_matcher = false;
  MatcherTrainingOptions& training = matcher_spec.matcher_training;
  // The model's checkpoints decide the matcher's: beside them, or none.
  training.checkpoint_dir = spec.training.checkpoint_dir.empty() ? "" : spec.training.checkpoint_dir + "/matcher";
  training.checkpoint_every = 1;
  training.resume = spec.training.resume && !training.checkpoint_dir.empty();
  ModelTrainingCallback renamed;
  if (progress) {
    renamed = [progress](const ModelTrainingProgress& p) {
      ModelTrainingProgress q = p;
      q.stage = "matcher-" + p.stage;
      return progress(q);
    };
  }
  const KindTrainingInput input{dataset, split, matcher_spec, cache, renamed};
  return KindInfo(ModelKind::kMatcher).train(input);
}

// Adds the matcher stage's summary to the trained model's training section.
absl::Status RecordMatcherStage(const TrainedModel& matcher, TrainedModel& trained) {
  nlohmann::json training = nlohmann::json::parse(trained.manifest.training_json, nullptr, false);
  nlohmann::json stage = nlohmann::json::parse(matcher.manifest.training_json, nullptr, false);
  if (!training.is_object() || !stage.is_object()) return absl::InternalError("training summary is not a JSON object");
  stage["trained_with_this_model"] = true;
  training["matcher"] = std::move(stage);
  trained.manifest.training_json = training.dump();
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<TrainedModel> TrainModel(const Dataset& dataset, const ModelTrainingSpec& spec, OperatorCache& cache,
                                        const ModelTrainingCallback& progress) {
  MESHAE_ASSIGN_OR_RETURN(const DatasetSplit* split, dataset.Split(spec.split));
  const ModelKindInfo& kind = KindInfo(spec.kind);
  if (kind.train == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat("model kind '", std::string(kind.name), "' cannot be trained"));
  }
  ModelTrainingSpec resolved = spec;
  std::optional<TrainedModel> matcher_stage;
  if (spec.train_matcher) {
    if (!kind.needs_basis || spec.build.maps != PointMapSource::kLearned) {
      return absl::InvalidArgumentError("train_matcher applies to a kind with a basis on maps 'learned'");
    }
    if (spec.build.matcher != nullptr) {
      return absl::InvalidArgumentError("train_matcher with a matcher given: use the matcher or train one, not both");
    }
    MESHAE_ASSIGN_OR_RETURN(matcher_stage, TrainMatcherStage(dataset, *split, spec, cache, progress));
    resolved.build.matcher = matcher_stage->matcher;
    resolved.train_matcher = false;
  }
  const KindTrainingInput input{dataset, *split, resolved, cache, progress};
  MESHAE_ASSIGN_OR_RETURN(TrainedModel trained, kind.train(input));
  // A model built on learned maps keeps its matcher, so that Encode matches new inputs the way its maps were made.
  if (kind.needs_basis && resolved.build.maps == PointMapSource::kLearned && resolved.build.matcher != nullptr) {
    MESHAE_RETURN_IF_ERROR(EmbedMatcher(resolved.build.matcher, trained));
  }
  if (matcher_stage) {
    MESHAE_RETURN_IF_ERROR(RecordMatcherStage(*matcher_stage, trained));
  }
  trained.manifest.kind = std::string(kind.manifest_kind);
  trained.manifest.created_utc = UtcTimestamp();
  return trained;
}

}  // namespace meshae
