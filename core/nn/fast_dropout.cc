#include "core/nn/fast_dropout.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>

#include <ATen/Parallel.h>

namespace meshae::nn {
namespace {

// splitmix64's finaliser: a bijective 64-bit mix with good avalanche, enough for dropout masks.
inline uint64_t Mix(uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace

torch::Tensor DropoutMask(const torch::Tensor& like, double probability, uint64_t seed) {
  torch::Tensor mask = torch::empty(like.sizes(), torch::TensorOptions().dtype(torch::kFloat32));
  float* out = mask.data_ptr<float>();
  const float scale = static_cast<float>(1.0 / (1.0 - probability));
  // Keep element i when the hash's top 32 bits are >= p * 2^32 (p exactly, to 2^-32).
  const uint64_t threshold = static_cast<uint64_t>(std::ldexp(probability, 32));
  at::parallel_for(0, mask.numel(), 16384, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      out[i] = (Mix(seed + static_cast<uint64_t>(i)) >> 32) >= threshold ? scale : 0.0f;
    }
  });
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
