#include "core/nn/fast_dropout.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>

#include <ATen/Parallel.h>

namespace meshae::nn {
namespace {

// Element i keeps its value when fmix32(i * golden + key) >= threshold: murmur3's 32-bit finaliser is a bijection
// with full avalanche, and 32-bit multiplies vectorise (measured: much faster than a scalar 64-bit splitmix;
// docs/benchmarks.md, "Dropout").
__attribute__((target_clones("avx512f", "avx2", "default")))
void MaskRange(int64_t begin, int64_t end, uint32_t key, uint64_t threshold, float scale, float* out) {
  for (int64_t i = begin; i < end; ++i) {
    uint32_t h = static_cast<uint32_t>(i) * 0x9E3779B9u + key;
    h ^= h >> 16;
    h *= 0x85EBCA6Bu;
    h ^= h >> 13;
    h *= 0xC2B2AE35u;
    h ^= h >> 16;
    out[i] = h >= threshold ? scale : 0.0f;
  }
}

}  // namespace

torch::Tensor DropoutMask(const torch::Tensor& like, double probability, uint64_t seed) {
  torch::Tensor mask = torch::empty(like.sizes(), torch::TensorOptions().dtype(torch::kFloat32));
  float* out = mask.data_ptr<float>();
  const float scale = static_cast<float>(1.0 / (1.0 - probability));
  // Keep an element when its 32-bit hash is >= p * 2^32 (p exactly, to 2^-32).
  const uint64_t threshold = static_cast<uint64_t>(std::ldexp(probability, 32));
  const uint32_t key = static_cast<uint32_t>(seed ^ (seed >> 32));
  at::parallel_for(0, mask.numel(), 65536,
                   [&](int64_t begin, int64_t end) { MaskRange(begin, end, key, threshold, scale, out); });
  return mask;
}

FastDropoutImpl::FastDropoutImpl(double probability) : probability_(probability) {
  if (!(probability >= 0 && probability < 1)) {
    throw std::invalid_argument("dropout probability must be in [0, 1)");
  }
}

torch::Tensor FastDropoutImpl::forward(const torch::Tensor& x) {
  if (!is_training() || probability_ == 0) return x;
  if (!x.is_cpu() || x.scalar_type() != torch::kFloat32) return torch::dropout(x, probability_, /*train=*/true);
  // One draw from the default generator per call: seeded runs repeat their masks exactly.
  const int64_t seed = torch::randint(std::numeric_limits<int64_t>::max(), {1}, torch::kInt64).item<int64_t>();
  return x * DropoutMask(x, probability_, static_cast<uint64_t>(seed));
}

}  // namespace meshae::nn
