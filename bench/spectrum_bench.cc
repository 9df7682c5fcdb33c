// The per-mesh spectral pipeline that meshae-lab spectrum times: Laplacian, k = 128 eigenpairs, tangent frames
// and gradient operators, on area-normalised meshes. Built-in meshes always run; real meshes are added with
//   MESHAE_BENCH_MESHES=../shared/data/faust_r/shapes/tr_reg_000.off:../shared/data/gallop/elephant/gallop-00.obj
// Results and the machine they were measured on: docs/benchmarks.md.
#include <cstdlib>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "absl/strings/str_split.h"
#include "core/data/synthetic_collection.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/normalization.h"
#include "core/mesh/primitives.h"
#include "core/spectral/mesh_operators.h"

namespace meshae {
namespace {

void RunPipeline(benchmark::State& state, TriMesh mesh, int threads) {
  if (!NormalizeArea(mesh).ok()) {
    state.SkipWithError("mesh has zero area");
    return;
  }
  MeshOperatorOptions options;
  options.k_eig = 128;
  options.eigensolver.threads = threads;
  for (auto _ : state) {
    absl::StatusOr<MeshOperators> ops = ComputeMeshOperators(mesh, options);
    if (!ops.ok()) {
      state.SkipWithError(std::string(ops.status().message()).c_str());
      return;
    }
    benchmark::DoNotOptimize(ops->evecs.data());
  }
  state.counters["vertices"] = static_cast<double>(mesh.num_vertices());
}

void RegisterAll() {
  for (int threads : {1, 2}) {
    benchmark::RegisterBenchmark(("Spectrum/icosphere10242/threads:" + std::to_string(threads)).c_str(),
                                 [threads](benchmark::State& s) { RunPipeline(s, MakeIcosphere(5), threads); })
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("Spectrum/synthetic4000/threads:" + std::to_string(threads)).c_str(),
                                 [threads](benchmark::State& s) {
                                   const ShapePose pose = RestPose(ShapeCategory::kQuadruped);
                                   absl::StatusOr<SyntheticShape> shape = GenerateSyntheticShape(pose, 4000, 7);
                                   if (!shape.ok()) {
                                     s.SkipWithError("synthetic shape failed");
                                     return;
                                   }
                                   RunPipeline(s, shape->mesh, threads);
                                 })
        ->Unit(benchmark::kMillisecond);
  }
  const char* env = std::getenv("MESHAE_BENCH_MESHES");
  if (!env) return;
  for (const std::string& path : std::vector<std::string>(absl::StrSplit(env, ':', absl::SkipEmpty()))) {
    for (int threads : {1, 2}) {
      benchmark::RegisterBenchmark(("Spectrum/" + path + "/threads:" + std::to_string(threads)).c_str(),
                                   [path, threads](benchmark::State& s) {
                                     absl::StatusOr<TriMesh> mesh = ReadMesh(path);
                                     if (!mesh.ok()) {
                                       s.SkipWithError(std::string(mesh.status().message()).c_str());
                                       return;
                                     }
                                     RunPipeline(s, *mesh, threads);
                                   })
          ->Unit(benchmark::kMillisecond);
    }
  }
}

}  // namespace
}  // namespace meshae

int main(int argc, char** argv) {
  meshae::RegisterAll();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
