// DiffusionNet (Sharp et al. 2022) in LibTorch, exactly as docs/design.md section 6 fixes it:
//   block(x) = x + MLP(concat[x, x_d, g]) with
//     x_d = Phi (exp(-lambda t) * (Phi^T M x))            learned diffusion, one time t per channel (init 0,
//                                                        clamped to >= 1e-8)
//     gx, gy = gradX x_d, gradY x_d                      spatial gradients in each vertex's tangent frame
//     bre = Are gx - Aim gy, bim = Are gy + Aim gx       a learned complex-linear map (no bias)
//     g = tanh(gx * bre + gy * bim)
//     MLP: 3C -> C -> C -> C, ReLU between, dropout (p) before every linear but the first when enabled
//     (FastDropout: LibTorch's own CPU dropout costs as much as the rest of a training step).
//   network: linear C_in -> C, N blocks, linear C -> C_out.
// Inputs are one mesh at a time (#V by channels) with that mesh's OperatorTensors: meshes of a collection have
// different vertex counts, so there is no batch dimension.
#pragma once

#include <torch/torch.h>

#include "core/nn/operator_tensors.h"

namespace meshae::nn {

inline constexpr double kMinDiffusionTime = 1e-8;

struct DiffusionNetOptions {
  int in_channels = 3;
  int out_channels = 3;
  int width = 128;   // C
  int blocks = 4;    // N
  bool dropout = false;
  double dropout_probability = 0.5;
};

// x_d = Phi (exp(-lambda t) * (Phi^T M x)) with t = max(time, 1e-8) per channel.
class LearnedTimeDiffusionImpl : public torch::nn::Module {
 public:
  explicit LearnedTimeDiffusionImpl(int channels);
  torch::Tensor forward(const torch::Tensor& x, const OperatorTensors& ops);
  // bfloat16 x in, bfloat16 x_d out (float32 accumulation): the block's bfloat16 path.
  torch::Tensor ForwardBFloat16(const torch::Tensor& x_bf16, const OperatorTensors& ops);
  torch::Tensor time;  // channels, initialised to 0

 private:
  torch::Tensor Decay(const OperatorTensors& ops);  // exp(-lambda t), k by C (clamps t as documented in .cc)
};
TORCH_MODULE(LearnedTimeDiffusion);

// Clamps every LearnedTimeDiffusion's time in `module` (recursively) to >= kMinDiffusionTime, in place. Trainers
// call it before the first step and after every optimiser step: the forward's own clamp only runs on a rank that
// had an example in the step, so without this a data-parallel rank with none (a short last step) would drift from
// the others (docs/design.md section 14).
void ClampDiffusionTimes(torch::nn::Module& module);

// g = tanh(gx * bre + gy * bim) from the diffused features.
class SpatialGradientFeaturesImpl : public torch::nn::Module {
 public:
  explicit SpatialGradientFeaturesImpl(int channels);
  // Products in the calling thread's matmul precision; x_diffused and the result are float32.
  torch::Tensor forward(const torch::Tensor& x_diffused, const OperatorTensors& ops);
  torch::nn::Linear a_real{nullptr}, a_imag{nullptr};

 private:
  torch::Tensor ComplexLinearWeight() const;  // [[Are^T, Aim^T], [-Aim^T, Are^T]], 2C by 2C
};
TORCH_MODULE(SpatialGradientFeatures);

class DiffusionNetBlockImpl : public torch::nn::Module {
 public:
  DiffusionNetBlockImpl(int width, bool dropout, double dropout_probability);
  // float32 in and out; the products run in the calling thread's matmul precision (core/nn/matmul_precision.h).
  torch::Tensor forward(const torch::Tensor& x, const OperatorTensors& ops);
  LearnedTimeDiffusion diffusion{nullptr};
  SpatialGradientFeatures gradient_features{nullptr};
  torch::nn::Sequential mlp{nullptr};

 private:
  torch::Tensor ForwardBFloat16(const torch::Tensor& x, const OperatorTensors& ops);
};
TORCH_MODULE(DiffusionNetBlock);

class DiffusionNetImpl : public torch::nn::Module {
 public:
  explicit DiffusionNetImpl(const DiffusionNetOptions& options);
  // x: #V by in_channels (float, on the operators' device). Returns #V by out_channels.
  torch::Tensor forward(const torch::Tensor& x, const OperatorTensors& ops);
  const DiffusionNetOptions& options() const { return options_; }

  torch::nn::Linear first{nullptr}, last{nullptr};
  std::vector<DiffusionNetBlock> blocks;

 private:
  DiffusionNetOptions options_;
};
TORCH_MODULE(DiffusionNet);

int64_t CountParameters(const torch::nn::Module& module);

}  // namespace meshae::nn
