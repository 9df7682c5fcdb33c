// LibTorch's threads, set deliberately (issue 5): intra-op threads for the network's products, and the BLAS
// library's own threads kept equal so that the two pools do not oversubscribe the cores.
#pragma once

#include <string>

namespace meshae::nn {

// threads >= 1: LibTorch intra-op threads and OpenBLAS threads; inter-op threads are set to 1 once (LibTorch
// allows that only before the first parallel work). threads < 1: hardware concurrency.
void ConfigureTorchThreads(int threads);
int TorchThreads();

// "LibTorch 1.13.1, 2 intra-op threads, OpenMP; BLAS: OpenBLAS, kernels SkylakeX (...)"
std::string DescribeTorchRuntime();

// Logs DescribeTorchRuntime() and warns (spdlog) when the BLAS is the reference one or runs old kernels.
void LogTorchRuntime();

}  // namespace meshae::nn
