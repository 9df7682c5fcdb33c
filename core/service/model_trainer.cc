#include "core/service/model_trainer.h"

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

absl::StatusOr<TrainedModel> TrainModel(const Dataset& dataset, const ModelTrainingSpec& spec, OperatorCache& cache,
                                        const ModelTrainingCallback& progress) {
  MESHAE_ASSIGN_OR_RETURN(const DatasetSplit* split, dataset.Split(spec.split));
  const ModelKindInfo& kind = KindInfo(spec.kind);
  if (kind.train == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat("model kind '", std::string(kind.name), "' cannot be trained"));
  }
  const KindTrainingInput input{dataset, *split, spec, cache, progress};
  MESHAE_ASSIGN_OR_RETURN(TrainedModel trained, kind.train(input));
  // A model built on learned maps keeps its matcher, so that Encode matches new inputs the way its maps were made.
  if (kind.needs_basis && spec.build.maps == PointMapSource::kLearned && spec.build.matcher != nullptr) {
    MESHAE_RETURN_IF_ERROR(EmbedMatcher(spec.build.matcher, trained));
  }
  trained.manifest.kind = std::string(kind.manifest_kind);
  trained.manifest.created_utc = UtcTimestamp();
  return trained;
}

}  // namespace meshae
