// meshae-lab bench-encode --dataset DIR [--split NAME] [--k1 48 --k2 45] [--unseen N] [--cached N] [--json]:
// Encode latency of the served pipeline (core/service/latent_service.h, the code path behind the Encode RPC,
// without the network): a linear model is trained on the split's train shapes into a temporary store, then
//   - unseen: each of N test shapes encoded once with an empty operator cache (operators + matching to every
//     template + pooling: what a mesh of never-seen connectivity costs); the model is resolved and its
//     templates' match sides prepared before timing, as a running server has them;
//   - cached: one test shape encoded N times with its operators cached (matching + pooling only).
// Reports p50 / p99 / mean seconds and throughput (1 / mean, one request at a time), the stage split, and the
// Draco wire size and round-trip error of the test meshes against OBJ text.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/common/timer.h"
#include "core/data/dataset.h"
#include "core/mesh/draco_codec.h"
#include "core/mesh/mesh_io.h"
#include "core/model/basis_builder.h"
#include "core/service/latent_service.h"
#include "core/service/model_kinds.h"
#include "core/store/model_store.h"
#include "tools/lab/basis_settings.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"

namespace meshae::lab {
namespace {

struct BenchEncodeOptions {
  std::string dataset_path;
  int unseen = 10;
  int cached = 20;
  bool json = false;
  BasisFlags basis;
};

struct Summary {
  double p50 = 0, p99 = 0, mean = 0;
  nlohmann::json Json() const { return {{"p50", p50}, {"p99", p99}, {"mean", mean}, {"per_second", 1.0 / mean}}; }
};

Summary Summarise(std::vector<double> seconds) {
  Summary s;
  std::sort(seconds.begin(), seconds.end());
  auto at = [&](double q) {
    const double pos = q * (seconds.size() - 1);
    const size_t lo = static_cast<size_t>(pos), hi = std::min(lo + 1, seconds.size() - 1);
    return seconds[lo] + (pos - lo) * (seconds[hi] - seconds[lo]);
  };
  s.p50 = at(0.5);
  s.p99 = at(0.99);
  for (double x : seconds) s.mean += x / seconds.size();
  return s;
}

int RunBenchEncode(BenchEncodeOptions options) {
  if (absl::Status s = ApplyBasisFlags(options.basis); !s.ok()) return Fail(s);
  absl::StatusOr<Dataset> dataset = LoadDataset(options.dataset_path);
  if (!dataset.ok()) return Fail(dataset.status(), options.dataset_path);
  const std::string split_name = options.basis.split.empty() ? dataset->splits.front().name : options.basis.split;
  absl::StatusOr<const DatasetSplit*> split = dataset->Split(split_name);
  if (!split.ok()) return Fail(split.status());
  if ((*split)->test.empty()) return Fail(absl::InvalidArgumentError("the split has no test shapes"));

  std::random_device rd;
  const std::string store_dir =
      (std::filesystem::temp_directory_path() / ("meshae-bench-store-" + std::to_string(rd()))).string();
  absl::StatusOr<std::unique_ptr<ModelStore>> store = ModelStore::Open(store_dir);
  if (!store.ok()) return Fail(store.status());
  Stopwatch train_watch;
  absl::StatusOr<BuiltBasis> built = BuildLatentBasis(*dataset, (*split)->train, options.basis.build, StderrProgress());
  if (!built.ok()) return Fail(built.status());
  ModelManifest manifest;
  manifest.name = "bench";
  manifest.kind = std::string(KindInfo(ModelKind::kLinear).manifest_kind);
  manifest.config_json = R"({"detail": "none"})";
  absl::StatusOr<std::shared_ptr<const StoredModel>> published = (*store)->Publish(manifest, built->basis);
  if (!published.ok()) return Fail(published.status());
  const double train_seconds = train_watch.Seconds();

  std::vector<TriMesh> meshes;
  for (int s : (*split)->test) {
    absl::StatusOr<TriMesh> mesh = LoadShapeMesh(*dataset, s);
    if (!mesh.ok()) return Fail(mesh.status());
    meshes.push_back(*std::move(mesh));
  }

  // One service, as in the server: the model and its templates' match sides are prepared once, before timing.
  OperatorCache cache;
  LatentService service(store->get(), &cache);
  if (absl::Status s = service.Resolve("bench", 0).status(); !s.ok()) return Fail(s);
  // Unseen: the operator cache emptied before every call, so nothing about the mesh is known beforehand.
  std::vector<double> unseen, unseen_operators, unseen_match;
  for (int i = 0; i < options.unseen; ++i) {
    cache.ClearMemory();
    const TriMesh& mesh = meshes[i % meshes.size()];
    Stopwatch watch;
    absl::StatusOr<EncodeResult> r = service.Encode("bench", 0, mesh, "", nullptr);
    if (!r.ok()) return Fail(r.status());
    unseen.push_back(watch.Seconds());
    unseen_operators.push_back(r->seconds.operators);
    unseen_match.push_back(r->seconds.match);
    std::fprintf(stderr, "[unseen %d/%d] %.3f s (operators %.3f, match %.3f)\n", i + 1, options.unseen, unseen.back(),
                 r->seconds.operators, r->seconds.match);
  }
  // Cached: the same mesh again and again.
  if (absl::StatusOr<EncodeResult> warm = service.Encode("bench", 0, meshes.front(), "", nullptr); !warm.ok()) {
    return Fail(warm.status());
  }
  std::vector<double> cached;
  for (int i = 0; i < options.cached; ++i) {
    Stopwatch watch;
    absl::StatusOr<EncodeResult> r = service.Encode("bench", 0, meshes.front(), "", nullptr);
    if (!r.ok()) return Fail(r.status());
    cached.push_back(watch.Seconds());
  }

  // Wire format: Draco (14-bit positions, level 7) vs OBJ text, and the Draco round-trip error.
  double draco_bytes = 0, obj_bytes = 0, max_error = 0, max_extent = 0;
  for (const TriMesh& mesh : meshes) {
    absl::StatusOr<std::string> draco = EncodeDraco(mesh);
    absl::StatusOr<std::string> obj = EncodeMesh(mesh, MeshFormat::kObj);
    if (!draco.ok() || !obj.ok()) return Fail(draco.ok() ? obj.status() : draco.status());
    draco_bytes += draco->size();
    obj_bytes += obj->size();
    absl::StatusOr<TriMesh> back = DecodeDraco(*draco);
    if (!back.ok()) return Fail(back.status());
    // Edgebreaker reorders vertices: compare each decoded vertex with its nearest original one.
    for (int64_t v = 0; v < back->num_vertices(); ++v) {
      const double d = (mesh.V.rowwise() - back->V.row(v)).rowwise().norm().minCoeff();
      max_error = std::max(max_error, d);
    }
    max_extent = std::max(max_extent, (mesh.V.colwise().maxCoeff() - mesh.V.colwise().minCoeff()).maxCoeff());
  }
  std::filesystem::remove_all(store_dir);

  const Summary u = Summarise(unseen), c = Summarise(cached);
  nlohmann::json out = {
      {"dataset", options.dataset_path},
      {"split", split_name},
      {"k1", options.basis.build.k1},
      {"k2", options.basis.build.k2},
      {"templates", built->basis.templates.size()},
      {"test_meshes", meshes.size()},
      {"mean_vertices", [&] {
         double v = 0;
         for (const TriMesh& m : meshes) v += m.num_vertices() / static_cast<double>(meshes.size());
         return v;
       }()},
      {"train_seconds", train_seconds},
      {"unseen", u.Json()},
      {"unseen_stages_mean", {{"operators", Summarise(unseen_operators).mean}, {"match", Summarise(unseen_match).mean}}},
      {"cached", c.Json()},
      {"draco",
       {{"bytes_per_mesh", draco_bytes / meshes.size()},
        {"obj_bytes_per_mesh", obj_bytes / meshes.size()},
        {"ratio", draco_bytes / obj_bytes},
        {"max_vertex_error", max_error},
        {"max_vertex_error_relative_to_extent", max_error / max_extent}}}};
  if (options.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    std::printf("unseen (%d): p50 %.3f s, p99 %.3f s, %.2f/s; cached (%d): p50 %.3f s, p99 %.3f s, %.2f/s\n",
                options.unseen, u.p50, u.p99, 1 / u.mean, options.cached, c.p50, c.p99, 1 / c.mean);
    std::printf("draco %.0f bytes per mesh vs OBJ %.0f (%.1f %%), max error %.3g (%.3g of the extent)\n",
                draco_bytes / meshes.size(), obj_bytes / meshes.size(), 100 * draco_bytes / obj_bytes, max_error,
                max_error / max_extent);
  }
  return kExitOk;
}

}  // namespace

void RegisterBenchEncodeCommand(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<BenchEncodeOptions>();
  CLI::App* cmd = app.add_subcommand("bench-encode", "Encode latency of the served pipeline, unseen and cached");
  cmd->add_option("--dataset", options->dataset_path, "dataset directory")->required();
  cmd->add_option("--unseen", options->unseen, "encodes of meshes with no cached operators")->check(CLI::Range(1, 10000));
  cmd->add_option("--cached", options->cached, "encodes of one mesh with cached operators")->check(CLI::Range(1, 10000));
  cmd->add_flag("--json", options->json, "print a JSON report");
  AddBasisFlags(cmd, options->basis);
  cmd->callback([options, &exit_code] { exit_code = RunBenchEncode(*options); });
}

}  // namespace meshae::lab
