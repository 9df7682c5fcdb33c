// One resolution of a training request for every front end (docs/design.md section 9): the server's Train RPC
// (server/ translates the proto into a TrainingRequest) and `meshae-lab train` (its flags) both call
// ResolveTraining, which fills what the request leaves open from one table of defaults per dataset kind and
// validates every option once, with the check defined next to each options struct (CheckBasisBuildOptions,
// CheckAutoencoderConfig, CheckAutoencoderTrainingOptions). Identical requests so give identical models,
// whichever front end sent them.
#pragma once

#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/model/autoencoder_model.h"
#include "core/model/autoencoder_training.h"
#include "core/model/basis_builder.h"
#include "core/service/model_kinds.h"
#include "core/service/model_trainer.h"

namespace meshae {

// The paper's configurations, by dataset kind: GALLOP k1 33, k2 26, F 40; FAUST (and every other layout) k1 48,
// k2 45, F 22. Global pooling widens F to k2 x F so that its 1 x F code is as large as the spectral k2 x F one.
struct TrainingDefaults {
  int k1 = 48;
  int k2 = 45;
  int latent_features = 22;
};
TrainingDefaults TrainingDefaultsFor(DatasetLayout layout);

// What a front end asks for. Every std::optional left empty takes its default from TrainingDefaultsFor and the
// rules below; the other fields are taken as given (their structs' own defaults are the documented ones).
struct TrainingRequest {
  ModelKind kind = ModelKind::kLinear;
  std::string dataset_label;    // what the manifest records as the dataset
  std::string split;            // empty: the dataset's default (first) split
  std::string detail = "none";  // kinds with a decoder detail only; others must leave it "none"
  std::optional<int> k1, k2;    // empty: the dataset's defaults (k2 also at most k1)
  // Empty: ground truth when the dataset has it, axiomatic matching otherwise.
  std::optional<PointMapSource> maps;
  // The rest of the basis build (matching, CLB alignment, threads); its k1, k2 and maps are replaced by the above.
  BasisBuildOptions build;
  // Learned kinds only: the network (its pooling follows `kind`) and its training.
  AutoencoderConfig network;
  std::optional<int> latent_features;  // empty: the dataset's F (x k2 for global pooling)
  AutoencoderTrainingOptions training;
  std::optional<double> distance_loss_weight;  // empty: 0 with ground-truth maps, 10 otherwise (section 7)
  // The matcher kind, and a kind that trains its own matcher (TrainsItsMatcher): the matcher's network and
  // training.
  MatcherConfig matcher;
  MatcherTrainingOptions matcher_training;
  bool matcher_options_given = false;  // refused for other requests, as learned_options_given
  bool basis_options_given = false;    // k1, k2 or maps were given: refused for a kind without a basis
  // Learned-kind settings were given (a front end sets this when its request carried any): refused for a kind that
  // is not learned, rather than silently ignored.
  bool learned_options_given = false;
};

// Maps "learned" asked for explicitly, by a kind with a basis, with no matcher in `build`: the pipeline then trains
// the matcher first (ModelTrainingSpec::train_matcher) on the same train shapes.
bool TrainsItsMatcher(const TrainingRequest& request);

// The checks that need no dataset (the kind, the detail, learned options given to a kind that is not learned, the
// training options, k2 <= k1 when both are set), so that a front end refuses them before it reads or writes any
// data.
// ResolveTraining runs them first; InvalidArgument naming the option, as ResolveTraining's.
absl::Status CheckTrainingRequest(const TrainingRequest& request);

// The spec TrainModel runs. InvalidArgument naming the option for anything out of range or that does not apply to
// the kind, an unknown split or one without train shapes; FailedPrecondition for ground-truth maps on a dataset
// without ground truth.
absl::StatusOr<ModelTrainingSpec> ResolveTraining(const TrainingRequest& request, const Dataset& dataset);

}  // namespace meshae
