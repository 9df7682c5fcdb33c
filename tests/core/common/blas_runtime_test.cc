// BLAS detection and the kernel choice behind EnsureFastMathRuntime.
#include "core/common/blas_runtime.h"

#include <cstdlib>

#include <gtest/gtest.h>

namespace meshae {
namespace {

TEST(BlasRuntimeTest, DetectsTheLinkedLibrary) {
  const BlasInfo info = DetectBlas();
  EXPECT_FALSE(info.library.empty());
  EXPECT_NE(DescribeBlas(info).find(info.library), std::string::npos);
  if (info.library == "OpenBLAS") EXPECT_FALSE(info.core.empty());
}

TEST(BlasRuntimeTest, ProposesNewerKernelsOnlyForOldOpenBlasCores) {
  __builtin_cpu_init();
  const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  BlasInfo old{"OpenBLAS", "", "Prescott", 1};
  EXPECT_EQ(BetterOpenBlasCore(old).empty(), !avx2);
  if (avx2) EXPECT_NE(BlasWarning(old).find("OPENBLAS_CORETYPE"), std::string::npos);
  EXPECT_EQ(BetterOpenBlasCore(BlasInfo{"OpenBLAS", "", "SkylakeX", 1}), "");
  EXPECT_EQ(BetterOpenBlasCore(BlasInfo{"OpenBLAS", "", "Haswell", 1}), "");
  EXPECT_EQ(BetterOpenBlasCore(BlasInfo{"BLIS", "", "", 0}), "");
}

TEST(BlasRuntimeTest, WarnsAboutTheReferenceBlas) {
  const BlasInfo reference{"reference", "", "", 0};
  EXPECT_FALSE(reference.optimized());
  EXPECT_NE(BlasWarning(reference).find("libopenblas0-pthread"), std::string::npos);
  EXPECT_EQ(BlasWarning(BlasInfo{"OpenBLAS", "", "SkylakeX", 2}), "");
}

TEST(BlasRuntimeTest, WarnsWhenTheEnvironmentHoldsOpenBlasOnOlderKernels) {
  __builtin_cpu_init();
  const bool avx512 = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                      __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq");
  const BlasInfo forced{"OpenBLAS", "", "Haswell", 1, "Haswell"};
  if (avx512) {
    EXPECT_NE(BlasWarning(forced).find("OPENBLAS_CORETYPE=Haswell in the environment"), std::string::npos)
        << BlasWarning(forced);
  } else {
    EXPECT_EQ(BlasWarning(forced), "");  // AVX2 is the best this CPU has
  }
  EXPECT_EQ(BlasWarning(BlasInfo{"OpenBLAS", "", "Haswell", 1, ""}), "");  // OpenBLAS's own choice
  EXPECT_EQ(BlasWarning(BlasInfo{"OpenBLAS", "", "SkylakeX", 1, "SkylakeX"}), "");
  // DetectBlas records the environment's value.
  const char* env = std::getenv("OPENBLAS_CORETYPE");
  const BlasInfo detected = DetectBlas();
  if (detected.library == "OpenBLAS") EXPECT_EQ(detected.forced_core, env == nullptr ? "" : env);
}

}  // namespace
}  // namespace meshae
