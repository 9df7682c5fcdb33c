// The learned autoencoder as a model kind, with spectral pooling (kind "autoencoder") or global pooling
// ("global-pooling"), registered in core/service/model_kinds.cc: trained by the basis stage, the examples and
// TrainAutoencoder; stored as the basis, the network's config and weights.bin; served by AutoencoderModel in the
// precision it was trained in (codec_loader.h).
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "core/model/latent_codec.h"
#include "core/service/codec_loader.h"
#include "core/service/model_trainer.h"
#include "core/store/model_store.h"

namespace meshae {

absl::StatusOr<TrainedModel> TrainAutoencoderKind(const KindTrainingInput& input);
absl::StatusOr<std::shared_ptr<const LatentCodec>> LoadAutoencoderKind(const StoredModel& stored,
                                                                       const CodecLoadOptions& options);
absl::StatusOr<std::string> AutoencoderKindArithmetic(const ModelManifest& manifest,
                                                      const CodecLoadOptions& options);

}  // namespace meshae
