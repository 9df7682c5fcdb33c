// The learned autoencoder (docs/design.md section 7) behind the LatentCodec interface: a DiffusionNet encoder,
// pooling through the CCLB (or the global-pooling ablation), and a DiffusionNet decoder on a template.
// This header is free of LibTorch so that the service and the server can hold models without its headers;
// the network lives in core/nn, and training reaches it through autoencoder_model_internal.h.
//
// Coordinates, as for the linear codec: Encode takes an area-normalised shape (the frame its operators were
// computed in); Decode returns area-normalised coordinates on the template's vertices.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/model/latent_codec.h"
#include "core/model/saved_basis.h"
#include "core/nn/matmul_precision.h"

namespace meshae {

enum class PoolingKind {
  kSpectral,  // z = pinv(Ytilde_s) Phi_s[:, :k1]^T M_s F_s, k2 by F (the paper's model)
  kGlobal,    // z = mass-weighted mean of F_s, 1 by F (docs/design.md section 5's ablation)
};
const char* PoolingKindName(PoolingKind kind);  // "spectral", "global"
absl::StatusOr<PoolingKind> ParsePoolingKind(std::string_view name);

struct AutoencoderConfig {
  PoolingKind pooling = PoolingKind::kSpectral;
  int latent_features = 22;  // F (global pooling: k2 x F of the spectral model, so that latent sizes match)
  int width = 128;           // DiffusionNet C
  int blocks = 4;            // DiffusionNet N (each of encoder and decoder)
  bool dropout = false;      // off with ground-truth maps (docs/design.md section 7)
  double dropout_probability = 0.5;  // of each dropout layer when dropout is on; in [0, 1)
  // The last three of the F pooled features are the input's xyz rather than learned (core/nn/mesh_autoencoder.h):
  // those columns of a code are the linear codec's, so the decoder always sees the shape's linear reconstruction.
  // Off: the paper's model. Needs F > 3 and spectral pooling.
  bool xyz_in_code = false;
  int k_eig = 128;           // eigenpairs DiffusionNet's diffusion uses
  uint64_t seed = 0;         // weight initialisation
};
inline constexpr int64_t kMaxAutoencoderParameters = 100'000'000;  // 400 MB of float weights
// InvalidArgument naming the field (sizes < 1, width over 4096, blocks over 64, k_eig < 1, dropout_probability
// outside [0, 1), xyz_in_code with F <= 3 or with global pooling) or the total when the network would exceed
// kMaxAutoencoderParameters.
absl::Status CheckAutoencoderConfig(const AutoencoderConfig& config);
// JSON object text for the store manifest's "config", and back (InvalidArgument for bad values of the network's
// keys; other keys of a manifest config, such as k1 or maps, are ignored).
std::string AutoencoderConfigJson(const AutoencoderConfig& config);
absl::StatusOr<AutoencoderConfig> ParseAutoencoderConfigJson(std::string_view json);

class AutoencoderModel : public LatentCodec {
 public:
  // A model with freshly initialised weights (seeded by config.seed). InvalidArgument for a bad config, a basis
  // that fails CheckSavedBasis, or templates whose operators have fewer than k_eig eigenpairs or no gradients.
  static absl::StatusOr<std::shared_ptr<AutoencoderModel>> Create(std::shared_ptr<const SavedBasis> basis,
                                                                  const AutoencoderConfig& config);
  ~AutoencoderModel() override;

  const SavedBasis& basis() const override;
  int code_rows() const override;
  int code_cols() const override;
  int encoder_k_eig() const override { return config().k_eig; }
  absl::StatusOr<Eigen::MatrixXd> Encode(const MeshOperators& shape_ops, const Eigen::MatrixXd& Ytilde_s,
                                         const VertexMatrix& normalized_xyz) const override;
  absl::StatusOr<VertexMatrix> Decode(int template_index, const Eigen::MatrixXd& z) const override;
  // Its products' precision: inference_precision(), else the calling thread's.
  std::string arithmetic() const override;

  const AutoencoderConfig& config() const;
  int64_t parameter_count() const;

  // Encode and Decode multiply in this precision (e.g. the one the model was trained in: each model scores best in
  // its own, docs/results.md) instead of the calling thread's (nn::CurrentMatmulPrecision). Under bfloat16 the
  // templates' operators get their bfloat16 copies here, once. Not thread-safe: call before the model is shared.
  void SetInferencePrecision(nn::MatmulPrecision precision);
  // Unset until SetInferencePrecision: the calling thread's precision applies.
  std::optional<nn::MatmulPrecision> inference_precision() const;

  // The weights file of a stored model (core/nn/parameter_io.h format), and loading it back (errors of
  // LoadParameters; the model is unchanged on error).
  std::string SerializeWeights() const;
  absl::Status LoadWeights(std::string_view bytes);

  struct Impl;  // autoencoder_model_internal.h
  Impl& impl() const { return *impl_; }

 private:
  AutoencoderModel();
  std::unique_ptr<Impl> impl_;
};

// The file name of the weights inside a stored model version.
inline constexpr char kAutoencoderWeightsFile[] = "weights.bin";

}  // namespace meshae
