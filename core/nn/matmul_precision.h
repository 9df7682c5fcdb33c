// The precision of the DiffusionNet blocks' matrix products (like torch.set_float32_matmul_precision).
//
// float32 (the default): every product in float32, the numerics docs/design.md section 6 describes.
// bfloat16: the large products of the blocks (spectral projections, the gradient features' 2C x 2C map, the MLPs)
// take bfloat16 inputs with float32 accumulation and give float32 results; parameters, optimiser state, residual
// sums, biases, the first and last linear layers, pooling and unpooling stay float32 (the mixed precision of
// PyTorch's CPU autocast). On CPUs with AMX or AVX-512 BF16, LibTorch's oneDNN runs those products many times
// faster than float32 SGEMM (docs/benchmarks.md, "DiffusionNet (LibTorch)"); elsewhere bfloat16 is emulated and
// slower, so the setters warn. Inputs are rounded to 8 significant bits (~0.4 % relative): docs/results.md
// measures what that does to training.
//
// Torch-free so that options structs and reports can name it. The setting is a process default plus an optional
// per-thread override (a training job in the server can run in bfloat16 beside float32 inference); LibTorch's
// intra-op threads only execute products whose precision the calling thread chose.
#pragma once

#include <optional>
#include <string_view>

#include "absl/status/statusor.h"

namespace meshae::nn {

enum class MatmulPrecision { kFloat32, kBFloat16 };

std::string_view MatmulPrecisionName(MatmulPrecision precision);  // "float32", "bfloat16"
// InvalidArgument naming the accepted values.
absl::StatusOr<MatmulPrecision> ParseMatmulPrecision(std::string_view name);

// Whether this CPU multiplies bfloat16 natively (AVX-512 BF16 or AMX-BF16).
bool CpuHasNativeBFloat16();

// The process default, for threads without an override. Warns (spdlog) when bfloat16 is chosen on a CPU without
// native bfloat16 products.
void SetDefaultMatmulPrecision(MatmulPrecision precision);
// The calling thread's precision: its override if a ScopedMatmulPrecision is alive on it, else the default.
MatmulPrecision CurrentMatmulPrecision();

// Overrides the calling thread's precision for a scope (a training run, a test) and restores the previous state.
class ScopedMatmulPrecision {
 public:
  explicit ScopedMatmulPrecision(MatmulPrecision precision);
  ~ScopedMatmulPrecision();
  ScopedMatmulPrecision(const ScopedMatmulPrecision&) = delete;
  ScopedMatmulPrecision& operator=(const ScopedMatmulPrecision&) = delete;

 private:
  std::optional<MatmulPrecision> previous_;
};

}  // namespace meshae::nn
