// The learned matcher as a model kind ("matcher", registered in core/service/model_kinds.cc): trained on the
// split's train shapes with no correspondence read (their operators and WKS, then TrainMatcher); stored as the
// network's config in the manifest and its weights in matcher.bin, with no basis; served by LearnedMatcher
// (Match with method "learned", and the maps of kinds trained with maps "learned").
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "core/model/learned_matcher.h"
#include "core/service/model_trainer.h"
#include "core/store/model_store.h"

namespace meshae {

inline constexpr char kMatcherWeightsFile[] = "matcher.bin";

absl::StatusOr<TrainedModel> TrainMatcherKind(const KindTrainingInput& input);
// FailedPrecondition naming the version when it is not a matcher; the weights' and config's errors otherwise.
absl::StatusOr<std::shared_ptr<const LearnedMatcher>> LoadMatcherKind(const StoredModel& stored);

// A model of another kind trained on learned maps carries its matcher: config key "matcher" (the matcher's config
// object) and the file matcher.bin. EmbedMatcher adds both to a trained model (TrainModel calls it for maps
// "learned"); LoadEmbeddedMatcher loads it back, null when the version carries none.
absl::Status EmbedMatcher(std::shared_ptr<const LearnedMatcher> matcher, TrainedModel& trained);
absl::StatusOr<std::shared_ptr<const LearnedMatcher>> LoadEmbeddedMatcher(const StoredModel& stored);

// The matcher's part of a manifest's config (its network) as JSON object text, and the training section's
// options: shared with the kinds that embed a matcher.
std::string MatcherTrainingOptionsJson(const MatcherTrainingOptions& options);

}  // namespace meshae
