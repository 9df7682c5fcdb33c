// The autoencoder's distance loss L2 (core/nn/reconstruction_loss.h), forward + backward, Euclidean (row blocks)
// and squared (the paper's, closed form), at template sizes of the
// real collections (FAUST_r ~5k vertices, GALLOP 12.8k-15.4k; the paper caps the subset at 20k), against the same
// loss written with torch::cdist and autograd (the previous code; its m x m intermediates and cdist's CPU backward
// are why DistanceLoss computes its own gradient block by block).
// Results and the machine they were measured on: docs/benchmarks.md.
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include "core/common/memory_reuse.h"
#include "core/nn/reconstruction_loss.h"

namespace meshae::nn {
namespace {

void RunLoss(benchmark::State& state, bool with_cdist, DistanceLossForm form = DistanceLossForm::kEuclidean) {
  const int64_t n = state.range(0);
  at::set_num_threads(static_cast<int>(state.range(1)));
  torch::manual_seed(0);
  const torch::Tensor target = torch::rand({n, 3});
  const torch::Tensor start = target + 0.01 * torch::randn({n, 3});
  for (auto _ : state) {
    torch::Tensor predicted = start.clone().requires_grad_(true);
    torch::Tensor loss;
    if (with_cdist) {
      loss = (torch::cdist(target, target) - torch::cdist(predicted, predicted)).pow(2).mean();
    } else {
      ReconstructionLossOptions options;
      options.distance_weight = 1.0;
      options.max_vertices = 1 << 30;
      options.form = form;
      loss = ReconstructionLoss(predicted, target, options, nullptr);
    }
    loss.backward();
    benchmark::DoNotOptimize(predicted.grad().data_ptr());
  }
}

void BM_DistanceLoss(benchmark::State& state) { RunLoss(state, false); }
void BM_DistanceLossCdistAutograd(benchmark::State& state) { RunLoss(state, true); }
void BM_SquaredDistanceLoss(benchmark::State& state) { RunLoss(state, false, DistanceLossForm::kSquared); }

BENCHMARK(BM_DistanceLoss)->ArgsProduct({{5000, 15000}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SquaredDistanceLoss)->ArgsProduct({{5000, 15000}, {1}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_DistanceLossCdistAutograd)->ArgsProduct({{5000}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace meshae::nn

// As meshae-lab and the server run (core/common/memory_reuse.h); GLIBC_TUNABLES=glibc.malloc.tcache_count=7 (a
// default value) leaves glibc's own thresholds, to measure without.
int main(int argc, char** argv) {
  meshae::ConfigureMemoryReuse();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
