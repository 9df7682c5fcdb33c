#include "core/service/model_kinds.h"

#include <optional>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/common/quoted.h"
#include "core/model/autoencoder_model.h"
#include "core/service/autoencoder_kind.h"
#include "core/service/linear_kind.h"
#include "core/service/matcher_kind.h"

namespace meshae {
namespace {

std::vector<ModelKindInfo> MakeRegistry() {
  std::vector<ModelKindInfo> kinds;
  ModelKindInfo linear;
  linear.kind = ModelKind::kLinear;
  linear.name = linear.manifest_kind = "linear";
  linear.summary = "the linear spectral codec over the CCLB";
  linear.decoder_detail = true;
  linear.serves_codes = true;
  linear.config_keys = {"detail"};
  linear.train = TrainLinearKind;
  linear.load = LoadLinearKind;
  linear.arithmetic = LinearKindArithmetic;
  kinds.push_back(linear);

  ModelKindInfo autoencoder;
  autoencoder.kind = ModelKind::kAutoencoder;
  autoencoder.name = autoencoder.manifest_kind = "autoencoder";
  autoencoder.summary = "DiffusionNet encoder and decoder with spectral pooling (the paper's model)";
  autoencoder.discriminator_key = "pooling";
  autoencoder.discriminator_value = "spectral";
  autoencoder.discriminator_default = true;  // versions written before pooling was recorded
  autoencoder.learned = true;
  autoencoder.serves_codes = true;
  autoencoder.files = {kAutoencoderWeightsFile};
  autoencoder.config_keys = {"pooling", "latent_features", "width", "blocks", "dropout", "dropout_probability",
                             "xyz_in_code", "k_eig", "seed", "parameters"};
  autoencoder.train = TrainAutoencoderKind;
  autoencoder.load = LoadAutoencoderKind;
  autoencoder.arithmetic = AutoencoderKindArithmetic;
  kinds.push_back(autoencoder);

  ModelKindInfo global = autoencoder;
  global.kind = ModelKind::kGlobalPooling;
  global.name = "global-pooling";
  global.summary = "the autoencoder with global pooling (the paper's ablation)";
  global.discriminator_value = "global";
  global.discriminator_default = false;
  kinds.push_back(global);

  ModelKindInfo matcher;
  matcher.kind = ModelKind::kMatcher;
  matcher.name = matcher.manifest_kind = "matcher";
  matcher.summary = "a learned matcher (DiffusionNet features, unsupervised functional maps: the paper's stage 1)";
  matcher.serves_matches = true;
  matcher.needs_basis = false;
  matcher.matcher_options = true;
  matcher.files = {kMatcherWeightsFile};
  matcher.config_keys = {"input", "k", "k_eig", "wks_energies", "width", "blocks", "features", "dropout",
                         "dropout_probability", "mu"};
  matcher.train = TrainMatcherKind;
  matcher.load_matcher = LoadMatcherKind;
  kinds.push_back(matcher);
  return kinds;
}

}  // namespace

const std::vector<ModelKindInfo>& ModelKinds() {
  static const std::vector<ModelKindInfo> kinds = MakeRegistry();
  return kinds;
}

const ModelKindInfo& KindInfo(ModelKind kind) { return ModelKinds()[static_cast<size_t>(kind)]; }

std::string_view ModelKindName(ModelKind kind) { return KindInfo(kind).name; }

std::string ModelKindNames() {
  std::string names;
  for (const ModelKindInfo& k : ModelKinds()) {
    if (!names.empty()) names += ", ";
    names += k.name;
  }
  return names;
}

absl::StatusOr<ModelKind> ParseModelKind(std::string_view name) {
  for (const ModelKindInfo& k : ModelKinds()) {
    if (k.name == name) return k.kind;
  }
  // A client's string: quote its start only.
  return absl::InvalidArgumentError(
      absl::StrCat("model kind ", Quoted(name, 32, '\''), " is none of ", ModelKindNames()));
}

absl::StatusOr<ModelKind> StoredModelKind(const ModelManifest& manifest) {
  std::optional<nlohmann::json> config;  // parsed only when kinds share the manifest kind
  for (const ModelKindInfo& k : ModelKinds()) {
    if (k.manifest_kind != manifest.kind) continue;
    if (k.discriminator_key.empty()) return k.kind;
    if (!config) {
      config = nlohmann::json::parse(manifest.config_json, nullptr, /*allow_exceptions=*/false);
      if (config->is_discarded() || !config->is_object()) {
        return absl::InvalidArgumentError(absl::StrCat("model ", manifest.name, " version ", manifest.version,
                                                       ": manifest config is not a JSON object"));
      }
    }
    const auto value = config->find(std::string(k.discriminator_key));
    if (value == config->end() ? k.discriminator_default
                               : value->is_string() && value->get<std::string>() == k.discriminator_value) {
      return k.kind;
    }
  }
  if (config) {
    return absl::InvalidArgumentError(absl::StrCat("model ", manifest.name, " version ", manifest.version,
                                                   ": its config names no known variant of kind '", manifest.kind,
                                                   "'"));
  }
  return absl::FailedPreconditionError(absl::StrCat("model ", manifest.name, " version ", manifest.version,
                                                    " is of kind '", manifest.kind,
                                                    "', which this server cannot serve"));
}

}  // namespace meshae
