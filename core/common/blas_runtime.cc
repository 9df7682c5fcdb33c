#include "core/common/blas_runtime.h"

#include <dlfcn.h>
#include <unistd.h>

#include <cstdlib>
#include <vector>

#include "absl/strings/str_cat.h"

namespace meshae {
namespace {

template <typename Fn>
Fn Lookup(const char* symbol) {
  return reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, symbol));
}

bool IsOldOpenBlasCore(const std::string& core) {
  // Kernel sets that predate AVX2: what DYNAMIC_ARCH falls back to on an unrecognised CPU.
  for (const char* old : {"Prescott", "Core2", "Penryn", "Dunnington", "Nehalem", "Atom", "Katmai", "Coppermine",
                          "Northwood", "Banias", "Sandybridge"}) {
    if (core == old) return true;
  }
  return false;
}

constexpr char kReexecMarker[] = "MESHAE_RUNTIME_REEXECUTED";

bool CpuHasAvx512() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq");
}

}  // namespace

BlasInfo DetectBlas() {
  BlasInfo info;
  if (auto get_config = Lookup<char* (*)()>("openblas_get_config")) {
    info.library = "OpenBLAS";
    info.config = get_config();
    if (auto get_core = Lookup<char* (*)()>("openblas_get_corename")) info.core = get_core();
    if (auto get_threads = Lookup<int (*)()>("openblas_get_num_threads")) info.threads = get_threads();
    if (const char* forced = std::getenv("OPENBLAS_CORETYPE")) info.forced_core = forced;
    return info;
  }
  if (Lookup<void*>("bli_info_get_version_str") != nullptr) {
    info.library = "BLIS";
    return info;
  }
  if (Lookup<void*>("MKL_Get_Version_String") != nullptr || Lookup<void*>("mkl_get_version_string") != nullptr) {
    info.library = "MKL";
    return info;
  }
  info.library = "reference";
  return info;
}

std::string BetterOpenBlasCore(const BlasInfo& info) {
  if (info.library != "OpenBLAS" || !IsOldOpenBlasCore(info.core)) return "";
  if (CpuHasAvx512()) return "SkylakeX";
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return "Haswell";
  return "";
}

void EnsureFastMathRuntime(int argc, char** argv) {
  if (const char* off = std::getenv("MESHAE_NO_BLAS_REEXEC"); off != nullptr && std::string(off) == "1") return;
  if (std::getenv(kReexecMarker) != nullptr) return;  // this is the re-executed process
  bool changed = false;
  if (std::getenv("OPENBLAS_CORETYPE") == nullptr) {  // unset: not the user's choice
    const std::string core = BetterOpenBlasCore(DetectBlas());
    if (!core.empty() && setenv("OPENBLAS_CORETYPE", core.c_str(), 1) == 0) changed = true;
  }
  if (std::getenv("OMP_WAIT_POLICY") == nullptr && setenv("OMP_WAIT_POLICY", "PASSIVE", 1) == 0) changed = true;
  if (!changed) return;
  if (setenv(kReexecMarker, "1", 1) != 0) return;  // without the marker the new process could re-execute again
  std::vector<char*> args(argv, argv + argc);
  args.push_back(nullptr);
  execv("/proc/self/exe", args.data());
  // Only reached when execv failed: go on as we are (the settings cannot take effect any more).
}

void SetBlasThreads(int threads) {
  if (threads < 1) return;
  if (auto set_threads = Lookup<void (*)(int)>("openblas_set_num_threads")) set_threads(threads);
}

std::string DescribeBlas(const BlasInfo& info) {
  std::string line = absl::StrCat("BLAS: ", info.library);
  if (!info.core.empty()) absl::StrAppend(&line, ", kernels ", info.core);
  if (info.threads > 0) absl::StrAppend(&line, ", ", info.threads, " threads");
  if (!info.config.empty()) absl::StrAppend(&line, " (", info.config, ")");
  return line;
}

std::string BlasWarning(const BlasInfo& info) {
  if (info.library == "reference") {
    return "the reference BLAS is in use: matrix products run about 20x slower. Install libopenblas0-pthread "
           "(scripts/setup does) so that Debian's alternatives select OpenBLAS.";
  }
  if (!BetterOpenBlasCore(info).empty()) {
    return absl::StrCat("OpenBLAS runs its ", info.core, " kernels on a CPU that supports ", BetterOpenBlasCore(info),
                        "'s (about 4x slower); set OPENBLAS_CORETYPE=", BetterOpenBlasCore(info), ".");
  }
  if (info.library == "OpenBLAS" && !info.forced_core.empty() && (info.core == "Haswell" || info.core == "Zen") &&
      CpuHasAvx512()) {
    return absl::StrCat("OPENBLAS_CORETYPE=", info.forced_core, " in the environment keeps OpenBLAS on its ",
                        info.core, " (AVX2) kernels on a CPU with AVX-512 (float32 products measured 1.6x slower); "
                        "unset it to let OpenBLAS choose, or set OPENBLAS_CORETYPE=SkylakeX.");
  }
  return "";
}

}  // namespace meshae
