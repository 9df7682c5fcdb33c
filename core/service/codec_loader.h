// From a stored model version to the LatentCodec that serves it, for any kind (the kind's loader in
// core/service/model_kinds.h), and the precision an autoencoder is served in. Serving (LatentService, meshae-lab
// eval) needs this and nothing of the trainer.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "core/model/latent_codec.h"
#include "core/nn/matmul_precision.h"
#include "core/store/model_store.h"

namespace meshae {

struct CodecLoadOptions {
  // The precision of an autoencoder's products. Unset: the one it was trained in (ServingMatmulPrecision), so that
  // a model is served as it scores best; set: this one for every model (e.g. to compare precisions).
  std::optional<nn::MatmulPrecision> matmul_precision;
};

// A "--matmul-precision" style choice: "model" (each model in the precision it was trained in) leaves the options
// unset; "float32" / "bfloat16" force that precision. InvalidArgument listing the choices otherwise.
absl::StatusOr<CodecLoadOptions> ParseCodecLoadPrecision(std::string_view choice);

// The precision a model trained in `training_precision` is served in when nothing forces one: the same, except
// bfloat16 on a CPU that only emulates it (slower than float32 there), which gets float32.
nn::MatmulPrecision ServingMatmulPrecision(nn::MatmulPrecision training_precision);

// The precision a stored model was trained in: its manifest's training options (float32 when they name none, as
// for linear codecs and models trained before the option existed). InvalidArgument naming the field when the
// manifest's value is not a precision.
absl::StatusOr<nn::MatmulPrecision> TrainedMatmulPrecision(const ModelManifest& manifest);

// The precision an autoencoder with this manifest is served in under `options`.
absl::StatusOr<nn::MatmulPrecision> ServedMatmulPrecision(const ModelManifest& manifest,
                                                          const CodecLoadOptions& options);

// The arithmetic LoadLatentCodec(stored, options) serves the model in, without loading it (what its codec's
// arithmetic() will say): "double" for a linear codec, the products' precision for an autoencoder.
// FailedPrecondition for an unknown kind; InvalidArgument for a bad recorded precision.
absl::StatusOr<std::string> ServedArithmetic(const ModelManifest& manifest, const CodecLoadOptions& options = {});

// The codec that serves `stored`, by its kind's loader. FailedPrecondition for an unknown kind or one that serves
// no codes; the loader's errors (naming the file) otherwise.
absl::StatusOr<std::shared_ptr<const LatentCodec>> LoadLatentCodec(const StoredModel& stored,
                                                                   const CodecLoadOptions& options = {});

// The complete load a server runs on a stored version before it may be listed (ModelStoreOptions::check_loaded):
// the kind is known and, for a kind that serves codes, its codec loads under `options` (config parsed, network
// built, weights read against their checksum). The codec is dropped; LatentService loads its own on first use.
absl::Status CheckStoredModelLoads(const StoredModel& stored, const CodecLoadOptions& options = {});

}  // namespace meshae
