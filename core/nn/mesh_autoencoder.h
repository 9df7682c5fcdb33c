// The paper's autoencoder as a LibTorch module (docs/design.md section 7), with pooling given as matrices so that one
// module serves both configurations of docs/design.md section 5:
//   spectral pooling: pool = pinv(Ytilde_s) Phi_s[:, :k1]^T M_s (k2 by #V_s), unpool = Phi_t[:, :k1] Ytilde_t
//                     (#V_t by k2)  -> z is k2 by F;
//   global pooling:   pool = M_s^T / sum(M_s) (1 by #V_s, the mass-weighted mean, which spectral pooling with
//                     k1 = k2 = 1 equals up to sign by the paper's Lemma), unpool = ones (#V_t by 1) -> z is 1 by F.
// Encoder: DiffusionNet(3 -> F) on the input's operators, then pool. Decoder: unpool onto the template, append the
// template's xyz, DiffusionNet(F + 3 -> 3) on the template's operators.
// With xyz_in_code the encoder's network outputs F - 3 features and the input's xyz is appended as the last three
// before pooling, so those three columns of z are the linear codec's code of the shape (same pooling) and the
// decoder always sees the linear reconstruction; the latent shape stays k by F.
#pragma once

#include <torch/torch.h>

#include "core/nn/diffusion_net.h"
#include "core/nn/operator_tensors.h"

namespace meshae::nn {

struct MeshAutoencoderOptions {
  int latent_features = 22;  // F
  int width = 128;
  int blocks = 4;
  bool dropout = false;
  double dropout_probability = 0.5;  // used when dropout is on
  bool xyz_in_code = false;          // the last 3 of the F pooled features are the input's xyz (needs F > 3)
};

// What the decoder needs of one template, as tensors (built once per template).
struct TemplateTensors {
  OperatorTensors ops;
  torch::Tensor xyz;     // #V_t by 3 (area-normalised template)
  torch::Tensor unpool;  // #V_t by k (k2, or 1 for global pooling)
};

class MeshAutoencoderImpl : public torch::nn::Module {
 public:
  explicit MeshAutoencoderImpl(const MeshAutoencoderOptions& options);

  // xyz #V by 3, pool k by #V -> z k by F.
  torch::Tensor Encode(const torch::Tensor& xyz, const OperatorTensors& ops, const torch::Tensor& pool);
  // z k by F -> xyz #V_t by 3 on the template's vertices.
  torch::Tensor Decode(const torch::Tensor& z, const TemplateTensors& target);

  const MeshAutoencoderOptions& options() const { return options_; }
  DiffusionNet encoder{nullptr}, decoder{nullptr};

 private:
  MeshAutoencoderOptions options_;
};
TORCH_MODULE(MeshAutoencoder);

}  // namespace meshae::nn
