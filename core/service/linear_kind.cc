#include "core/service/linear_kind.h"

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/model/linear_codec_model.h"
#include "core/service/basis_stage.h"

namespace meshae {

absl::StatusOr<TrainedModel> TrainLinearKind(const KindTrainingInput& input) {
  MESHAE_ASSIGN_OR_RETURN(BasisStage stage, RunBasisStage(input));
  stage.config["detail"] = input.spec.detail;
  stage.config["latent_rows"] = stage.build.k2;
  stage.config["latent_cols"] = 3;
  stage.training["seconds"] = stage.built.report.seconds.total;
  TrainedModel out;
  out.basis = std::move(stage.built.basis);
  out.manifest.config_json = stage.config.dump();
  out.manifest.training_json = stage.training.dump();
  out.manifest.metrics_json = stage.metrics.dump();
  return out;
}

absl::StatusOr<std::shared_ptr<const LatentCodec>> LoadLinearKind(const StoredModel& stored,
                                                                  const CodecLoadOptions& options) {
  const nlohmann::json config = nlohmann::json::parse(stored.manifest.config_json, nullptr, false);
  if (config.is_discarded() || !config.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(stored.directory, ": manifest config is not a JSON object"));
  }
  const nlohmann::json detail = config.value("detail", nlohmann::json("none"));
  if (!detail.is_string()) {
    return absl::InvalidArgumentError(absl::StrCat(stored.directory, ": config detail must be a string"));
  }
  absl::StatusOr<CodecDetail> d = ParseCodecDetail(detail.get<std::string>());
  if (!d.ok()) return Annotate(d.status(), stored.directory);
  MESHAE_ASSIGN_OR_RETURN(LinearCodecModel codec, LinearCodecModel::Create(stored.basis, *d));
  return std::shared_ptr<const LatentCodec>(std::make_shared<const LinearCodecModel>(std::move(codec)));
}

absl::StatusOr<std::string> LinearKindArithmetic(const ModelManifest& manifest, const CodecLoadOptions& options) {
  return std::string("double");
}

}  // namespace meshae
