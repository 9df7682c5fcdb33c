#include "core/nn/matmul_precision.h"

#include <atomic>
#include <string>

#include <spdlog/spdlog.h>

#include "absl/strings/str_cat.h"

namespace meshae::nn {
namespace {

std::atomic<MatmulPrecision> g_default_precision{MatmulPrecision::kFloat32};
thread_local std::optional<MatmulPrecision> t_override;

void WarnIfEmulated(MatmulPrecision precision) {
  if (precision == MatmulPrecision::kBFloat16 && !CpuHasNativeBFloat16()) {
    spdlog::warn("matmul precision bfloat16: this CPU has neither AVX-512 BF16 nor AMX, so bfloat16 products are "
                 "emulated and slower than float32");
  }
}

}  // namespace

std::string_view MatmulPrecisionName(MatmulPrecision precision) {
  return precision == MatmulPrecision::kBFloat16 ? "bfloat16" : "float32";
}

absl::StatusOr<MatmulPrecision> ParseMatmulPrecision(std::string_view name) {
  if (name == "float32") return MatmulPrecision::kFloat32;
  if (name == "bfloat16") return MatmulPrecision::kBFloat16;
  return absl::InvalidArgumentError(
      absl::StrCat("matmul precision '", std::string(name), "' is not one of float32, bfloat16"));
}

bool CpuHasNativeBFloat16() {
#if defined(__x86_64__) && defined(__GNUC__)
  __builtin_cpu_init();
#if defined(__clang__)
  // clang (14, the fuzz build's) refuses "amx-bf16" here at compile time; every CPU with AMX-BF16 so far also has
  // AVX512-BF16.
  return __builtin_cpu_supports("avx512bf16");
#else
  return __builtin_cpu_supports("avx512bf16") || __builtin_cpu_supports("amx-bf16");
#endif
#else
  return false;
#endif
}

void SetDefaultMatmulPrecision(MatmulPrecision precision) {
  WarnIfEmulated(precision);
  g_default_precision.store(precision, std::memory_order_relaxed);
}

MatmulPrecision CurrentMatmulPrecision() {
  return t_override.has_value() ? *t_override : g_default_precision.load(std::memory_order_relaxed);
}

ScopedMatmulPrecision::ScopedMatmulPrecision(MatmulPrecision precision) : previous_(t_override) {
  if (precision != CurrentMatmulPrecision()) WarnIfEmulated(precision);
  t_override = precision;
}

ScopedMatmulPrecision::~ScopedMatmulPrecision() { t_override = previous_; }

}  // namespace meshae::nn
