#include "core/service/training_request.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/common/quoted.h"
#include "core/common/status_macros.h"
#include "core/fmap/linear_codec.h"

namespace meshae {
namespace {

// The split the model learns from: named, or the dataset's first; it must have train shapes.
absl::StatusOr<std::string> ResolveSplit(const std::string& requested, const Dataset& dataset) {
  if (dataset.splits.empty()) return absl::InvalidArgumentError("the dataset has no splits");
  const std::string name = requested.empty() ? dataset.splits.front().name : requested;
  MESHAE_ASSIGN_OR_RETURN(const DatasetSplit* split, dataset.Split(name));
  if (split->train.empty()) return absl::InvalidArgumentError(absl::StrCat("split '", name, "' has no train shapes"));
  return name;
}

absl::StatusOr<BasisBuildOptions> ResolveBasis(const TrainingRequest& request, const Dataset& dataset,
                                               const TrainingDefaults& defaults) {
  BasisBuildOptions build = request.build;
  build.cache = nullptr;  // TrainModel's cache
  build.k1 = request.k1.value_or(defaults.k1);
  build.k2 = request.k2.value_or(std::min(defaults.k2, build.k1));
  // The templates' operators carry at least the network's eigenpairs.
  build.template_k_eig = std::max(build.template_k_eig, build.k1);
  const bool has_ground_truth = dataset.ground_truth != GroundTruthKind::kNone;
  build.maps = request.maps.value_or(has_ground_truth ? PointMapSource::kGroundTruth : PointMapSource::kAxiomatic);
  if (build.maps == PointMapSource::kGroundTruth && !has_ground_truth) {
    return absl::FailedPreconditionError("maps 'gt': the training data has no ground-truth correspondence");
  }
  // Learned maps without a matcher: the pipeline trains one first (TrainsItsMatcher).
  MESHAE_RETURN_IF_ERROR(CheckBasisBuildSettings(build));
  return build;
}

// The network and its training for a learned kind.
absl::Status ResolveLearned(const TrainingRequest& request, const TrainingDefaults& defaults,
                            ModelTrainingSpec& spec) {
  spec.autoencoder = request.network;
  spec.autoencoder.pooling = request.kind == ModelKind::kGlobalPooling ? PoolingKind::kGlobal : PoolingKind::kSpectral;
  spec.autoencoder.latent_features =
      request.latent_features.value_or(spec.autoencoder.pooling == PoolingKind::kGlobal
                                           ? spec.build.k2 * defaults.latent_features
                                           : defaults.latent_features);
  MESHAE_RETURN_IF_ERROR(CheckAutoencoderConfig(spec.autoencoder));
  // The training options were checked by CheckTrainingRequest (with the weight as given, or 0); either default of
  // the distance weight is in range.
  spec.training = request.training;
  spec.training.distance_loss_weight = request.distance_loss_weight.value_or(
      spec.build.maps == PointMapSource::kGroundTruth ? 0.0 : 10.0);
  return absl::OkStatus();
}

}  // namespace

TrainingDefaults TrainingDefaultsFor(DatasetLayout layout) {
  TrainingDefaults defaults;  // FAUST's, for every layout but GALLOP's
  if (layout == DatasetLayout::kGallop) {
    defaults.k1 = 33;
    defaults.k2 = 26;
    defaults.latent_features = 40;
  }
  return defaults;
}

bool TrainsItsMatcher(const TrainingRequest& request) {
  return KindInfo(request.kind).needs_basis && request.maps == PointMapSource::kLearned &&
         request.build.matcher == nullptr;
}

absl::Status CheckTrainingRequest(const TrainingRequest& request) {
  const ModelKindInfo& kind = KindInfo(request.kind);
  if (kind.train == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat("model kind '", std::string(kind.name), "' cannot be trained"));
  }
  if (kind.decoder_detail) {
    MESHAE_RETURN_IF_ERROR(ParseCodecDetail(request.detail).status());
  } else if (request.detail != CodecDetailName(CodecDetail::kNone)) {
    return absl::InvalidArgumentError(absl::StrCat("detail ", Quoted(request.detail, 32, '\''), ": kind '",
                                                   std::string(kind.name),
                                                   "' has no decoder detail (only linear models do)"));
  }
  if (request.learned_options_given && !kind.learned) {
    return absl::InvalidArgumentError(absl::StrCat("autoencoder options apply to learned kinds, not '",
                                                   std::string(kind.name), "'"));
  }
  if (request.matcher_options_given && !kind.matcher_options && !TrainsItsMatcher(request)) {
    return absl::InvalidArgumentError(absl::StrCat("matcher options apply to the matcher kind and to a kind "
                                                   "trained on maps 'learned' without a matcher, not '",
                                                   std::string(kind.name), "'"));
  }
  if (!kind.needs_basis && (request.basis_options_given || request.k1 || request.k2 || request.maps)) {
    return absl::InvalidArgumentError(absl::StrCat("kind '", std::string(kind.name),
                                                   "' has no latent basis: k1, k2 and maps do not apply"));
  }
  if (kind.matcher_options || TrainsItsMatcher(request)) {
    MESHAE_RETURN_IF_ERROR(CheckMatcherConfig(request.matcher));
    MESHAE_RETURN_IF_ERROR(CheckMatcherTrainingOptions(request.matcher_training));
  }
  if (kind.learned) {
    AutoencoderTrainingOptions training = request.training;
    training.distance_loss_weight = request.distance_loss_weight.value_or(0.0);
    MESHAE_RETURN_IF_ERROR(CheckAutoencoderTrainingOptions(training));
  }
  if (request.k1 && request.k2 && *request.k2 > *request.k1) {
    return absl::InvalidArgumentError(absl::StrCat("need k2 <= k1, got k1 = ", *request.k1, ", k2 = ", *request.k2));
  }
  return absl::OkStatus();
}

absl::StatusOr<ModelTrainingSpec> ResolveTraining(const TrainingRequest& request, const Dataset& dataset) {
  MESHAE_RETURN_IF_ERROR(CheckTrainingRequest(request));
  ModelTrainingSpec spec;
  spec.kind = request.kind;
  spec.detail = request.detail;
  spec.dataset_label = request.dataset_label;
  MESHAE_ASSIGN_OR_RETURN(spec.split, ResolveSplit(request.split, dataset));
  const TrainingDefaults defaults = TrainingDefaultsFor(dataset.layout);
  const ModelKindInfo& kind = KindInfo(request.kind);
  if (kind.needs_basis) {
    MESHAE_ASSIGN_OR_RETURN(spec.build, ResolveBasis(request, dataset, defaults));
  } else {
    spec.build = request.build;  // its threads and mesh-read limits still apply to reading the shapes
    spec.build.cache = nullptr;
  }
  if (kind.learned) MESHAE_RETURN_IF_ERROR(ResolveLearned(request, defaults, spec));
  spec.train_matcher = TrainsItsMatcher(request);
  if (kind.matcher_options || spec.train_matcher) {
    spec.matcher = request.matcher;
    spec.matcher_training = request.matcher_training;
  }
  // The matcher a job trains first runs its products in the job's precision (its own request has no such field).
  if (spec.train_matcher) spec.matcher_training.matmul_precision = request.training.matmul_precision;
  return spec;
}

}  // namespace meshae
