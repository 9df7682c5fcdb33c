// The model kinds, in one registry (docs/design.md section 11): every place that needs to know what kinds exist,
// what each is called, what its manifest holds, what it can serve and how it is trained or loaded asks here, so
// that a new kind is one entry in model_kinds.cc plus its own files (and its options in the proto).
//
// A kind has two names: `name` is what users type (Train's kind, `meshae-lab train --model`, reports), and
// `manifest_kind` is what a stored version's manifest.json records. They differ only for global pooling, which is
// stored as kind "autoencoder" with config pooling "global" (the network is the autoencoder with another pooling),
// so versions written before the registry existed load unchanged.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/model/latent_codec.h"
#include "core/store/model_store.h"

namespace meshae {

enum class ModelKind {
  kLinear,         // the linear spectral codec over the CCLB (no learned weights)
  kAutoencoder,    // DiffusionNet encoder, spectral pooling, DiffusionNet decoder (the paper's model)
  kGlobalPooling,  // the autoencoder with global pooling (the paper's ablation)
  kMatcher,        // a learned matcher (the paper's stage 1): no basis, serves Match and maps for other kinds
};

struct CodecLoadOptions;       // core/service/codec_loader.h
struct ModelTrainingSpec;      // core/service/model_trainer.h
struct KindTrainingInput;      // core/service/model_trainer.h
struct TrainedModel;           // core/service/model_trainer.h
class LearnedMatcher;          // core/model/learned_matcher.h

struct ModelKindInfo {
  ModelKind kind = ModelKind::kLinear;
  std::string_view name;           // "linear", "autoencoder", "global-pooling"
  std::string_view manifest_kind;  // manifest.json "kind"
  // Kinds sharing a manifest kind are told apart by one config key's string value (global pooling: "pooling" is
  // "global"); `discriminator_default` marks the kind a config without the key belongs to.
  std::string_view discriminator_key;
  std::string_view discriminator_value;
  bool discriminator_default = false;
  std::string_view summary;        // one line for help texts
  // A network trained by gradient descent: the request's autoencoder options apply (epochs, learning rate, ...).
  bool learned = false;
  bool decoder_detail = false;     // accepts a linear decoder detail ("none" | "template")
  bool serves_codes = false;       // Encode, Decode, Interpolate, Combine
  bool serves_matches = false;     // Match with method "learned"
  bool needs_basis = true;         // built on a CCLB (basis/ in the version); false: the request's basis options
                                   // (k1, k2, maps) do not apply
  bool matcher_options = false;    // the request's matcher options apply (network and training)
  // Files of a version beyond manifest.json and basis/ (the store checksums them all).
  std::vector<std::string_view> files;
  // Keys its manifest config holds (beyond k1, k2, maps, category_aligned, latent_rows, latent_cols, which every
  // kind built on a basis records).
  std::vector<std::string_view> config_keys;

  // Training, after ResolveTraining: the kind's stages and its manifest sections (core/service/model_trainer.h).
  absl::StatusOr<TrainedModel> (*train)(const KindTrainingInput& input) = nullptr;
  // Serving: the codec of a stored version, and the arithmetic it would be served in without loading it.
  absl::StatusOr<std::shared_ptr<const LatentCodec>> (*load)(const StoredModel& stored,
                                                             const CodecLoadOptions& options) = nullptr;
  absl::StatusOr<std::string> (*arithmetic)(const ModelManifest& manifest, const CodecLoadOptions& options) = nullptr;
  // Serving matches: the learned matcher of a stored version (kinds with serves_matches).
  absl::StatusOr<std::shared_ptr<const LearnedMatcher>> (*load_matcher)(const StoredModel& stored) = nullptr;
};

// Every kind, in enum order.
const std::vector<ModelKindInfo>& ModelKinds();
const ModelKindInfo& KindInfo(ModelKind kind);
std::string_view ModelKindName(ModelKind kind);
// "linear, autoencoder, global-pooling" (for messages and help texts).
std::string ModelKindNames();
// A user's kind name; InvalidArgument listing the kinds otherwise (quoting at most 32 characters of `name`).
absl::StatusOr<ModelKind> ParseModelKind(std::string_view name);
// The kind of a stored version from its manifest's kind and config; FailedPrecondition naming the version for a
// kind this build does not know, InvalidArgument for a config that is not a JSON object.
absl::StatusOr<ModelKind> StoredModelKind(const ModelManifest& manifest);

}  // namespace meshae
