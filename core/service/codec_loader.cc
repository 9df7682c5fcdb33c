#include "core/service/codec_loader.h"

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/common/quoted.h"
#include "core/common/status_macros.h"
#include "core/service/matcher_kind.h"
#include "core/service/model_kinds.h"

namespace meshae {
namespace {

using Json = nlohmann::json;

// The kind of `manifest`, which must serve codes.
absl::StatusOr<const ModelKindInfo*> CodecKind(const ModelManifest& manifest) {
  MESHAE_ASSIGN_OR_RETURN(const ModelKind kind, StoredModelKind(manifest));
  const ModelKindInfo& info = KindInfo(kind);
  if (!info.serves_codes || info.load == nullptr) {
    return absl::FailedPreconditionError(absl::StrCat("model ", manifest.name, " version ", manifest.version,
                                                      " is of kind '", std::string(info.name),
                                                      "', which serves no codes"));
  }
  return &info;
}

}  // namespace

absl::StatusOr<CodecLoadOptions> ParseCodecLoadPrecision(std::string_view choice) {
  CodecLoadOptions options;
  if (choice == "model") return options;
  absl::StatusOr<nn::MatmulPrecision> forced = nn::ParseMatmulPrecision(choice);
  if (!forced.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("precision ", Quoted(choice, 32, '\''),
                                                   " is none of model, float32, bfloat16"));
  }
  options.matmul_precision = *forced;
  return options;
}

nn::MatmulPrecision ServingMatmulPrecision(nn::MatmulPrecision training_precision) {
  if (training_precision == nn::MatmulPrecision::kBFloat16 && !nn::CpuHasNativeBFloat16()) {
    return nn::MatmulPrecision::kFloat32;
  }
  return training_precision;
}

absl::StatusOr<nn::MatmulPrecision> TrainedMatmulPrecision(const ModelManifest& manifest) {
  if (manifest.training_json.empty()) return nn::MatmulPrecision::kFloat32;
  const Json training = Json::parse(manifest.training_json, nullptr, /*allow_exceptions=*/false);
  if (training.is_discarded() || !training.is_object()) {
    return absl::InvalidArgumentError("manifest training is not a JSON object");
  }
  const auto options = training.find("options");
  if (options == training.end() || !options->is_object()) return nn::MatmulPrecision::kFloat32;
  const auto precision = options->find("matmul_precision");
  if (precision == options->end()) return nn::MatmulPrecision::kFloat32;
  if (!precision->is_string()) {
    return absl::InvalidArgumentError("manifest training.options.matmul_precision must be a string");
  }
  absl::StatusOr<nn::MatmulPrecision> parsed = nn::ParseMatmulPrecision(precision->get<std::string>());
  if (!parsed.ok()) return Annotate(parsed.status(), "manifest training.options.matmul_precision");
  return *parsed;
}

absl::StatusOr<nn::MatmulPrecision> ServedMatmulPrecision(const ModelManifest& manifest,
                                                          const CodecLoadOptions& options) {
  if (options.matmul_precision) return *options.matmul_precision;
  MESHAE_ASSIGN_OR_RETURN(nn::MatmulPrecision trained, TrainedMatmulPrecision(manifest));
  return ServingMatmulPrecision(trained);
}

absl::StatusOr<std::string> ServedArithmetic(const ModelManifest& manifest, const CodecLoadOptions& options) {
  MESHAE_ASSIGN_OR_RETURN(const ModelKindInfo* kind, CodecKind(manifest));
  return kind->arithmetic(manifest, options);
}

absl::StatusOr<std::shared_ptr<const LatentCodec>> LoadLatentCodec(const StoredModel& stored,
                                                                   const CodecLoadOptions& options) {
  MESHAE_ASSIGN_OR_RETURN(const ModelKindInfo* kind, CodecKind(stored.manifest));
  return kind->load(stored, options);
}

absl::Status CheckStoredModelLoads(const StoredModel& stored, const CodecLoadOptions& options) {
  MESHAE_ASSIGN_OR_RETURN(const ModelKind kind, StoredModelKind(stored.manifest));
  const ModelKindInfo& info = KindInfo(kind);
  if (info.needs_basis && stored.basis == nullptr) {
    return absl::FailedPreconditionError(absl::StrCat(stored.directory, ": a ", std::string(info.name),
                                                      " model needs basis/, which this version lacks"));
  }
  if (info.load_matcher != nullptr) {
    MESHAE_RETURN_IF_ERROR(info.load_matcher(stored).status());
  } else {
    MESHAE_RETURN_IF_ERROR(LoadEmbeddedMatcher(stored).status());  // a model trained on learned maps
  }
  if (!info.serves_codes || info.load == nullptr) return absl::OkStatus();
  return info.load(stored, options).status();
}

}  // namespace meshae
