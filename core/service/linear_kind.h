// The linear spectral codec as a model kind (registered in core/service/model_kinds.cc): trained by building the
// basis alone, stored as the basis plus config "detail", served by LinearCodecModel in double precision.
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "core/fmap/linear_codec.h"
#include "core/model/latent_codec.h"
#include "core/service/codec_loader.h"
#include "core/service/model_trainer.h"
#include "core/store/model_store.h"

namespace meshae {

absl::StatusOr<TrainedModel> TrainLinearKind(const KindTrainingInput& input);
absl::StatusOr<std::shared_ptr<const LatentCodec>> LoadLinearKind(const StoredModel& stored,
                                                                  const CodecLoadOptions& options);
absl::StatusOr<std::string> LinearKindArithmetic(const ModelManifest& manifest, const CodecLoadOptions& options);

}  // namespace meshae
