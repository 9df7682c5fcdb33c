// Dropout whose mask comes from a counter-based hash instead of LibTorch's CPU Bernoulli sampler.
//
// Why: LibTorch's CPU dropout draws one Bernoulli sample at a time from a serial generator. For the FAUST
// autoencoder with dropout on (16 layers of #V x 128 per step) it made the training step much slower. Here one
// 64-bit seed is drawn from LibTorch's default generator per call (so torch::manual_seed still makes runs
// reproducible and resumable), and element i keeps its value when a 32-bit hash of (i, seed) says so:
// independent, vectorised, parallel and cheap (both measured: docs/benchmarks.md, "Dropout").
// (Indices wrap at 2^32 elements: a tensor that large would repeat its mask; the network's are ~10^6.)
//
// Semantics are those of torch::nn::Dropout: in training, each element is zeroed with probability p and the
// survivors are scaled by 1 / (1 - p); in eval mode (or with p = 0) the input passes through unchanged.
// Tensors that are not float32 on the CPU fall back to torch::dropout.
#pragma once

#include <torch/torch.h>

namespace meshae::nn {

class FastDropoutImpl : public torch::nn::Module {
 public:
  explicit FastDropoutImpl(double probability = 0.5);
  torch::Tensor forward(const torch::Tensor& x);
  double probability() const { return probability_; }

 private:
  double probability_;
};
TORCH_MODULE(FastDropout);

// The float mask (0 or 1 / (1 - p)) FastDropout multiplies by: shape of `like`, elements keyed by seed + index.
torch::Tensor DropoutMask(const torch::Tensor& like, double probability, uint64_t seed);

}  // namespace meshae::nn
