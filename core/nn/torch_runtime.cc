#include "core/nn/torch_runtime.h"

#include <thread>

#include <ATen/Parallel.h>
#include <spdlog/spdlog.h>
#include <torch/torch.h>
#include <torch/version.h>

#include "absl/strings/str_cat.h"
#include "core/common/blas_runtime.h"

namespace meshae::nn {

void ConfigureTorchThreads(int threads) {
  if (threads < 1) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  static const bool interop_once = [] {
    try {
      at::set_num_interop_threads(1);
    } catch (const std::exception&) {
      // Already started: nothing to do.
    }
    return true;
  }();
  (void)interop_once;
  torch::set_num_threads(threads);
  SetBlasThreads(threads);
}

int TorchThreads() { return torch::get_num_threads(); }

std::string DescribeTorchRuntime() {
  return absl::StrCat("LibTorch ", TORCH_VERSION_MAJOR, ".", TORCH_VERSION_MINOR, ".", TORCH_VERSION_PATCH, ", ", torch::get_num_threads(), " intra-op threads; ",
                      DescribeBlas(DetectBlas()));
}

void LogTorchRuntime() {
  const BlasInfo blas = DetectBlas();
  spdlog::info("{}", DescribeTorchRuntime());
  if (const std::string warning = BlasWarning(blas); !warning.empty()) spdlog::warn("{}", warning);
}

}  // namespace meshae::nn
