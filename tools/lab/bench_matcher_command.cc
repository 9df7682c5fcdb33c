// meshae-lab bench matcher MESH [--matcher DIR] [--shapes-per-step 4] [--threads 1] [--reps 5] [--json]: the
// learned matcher's costs on one mesh, medians of --reps after one warm-up:
//   operators   area normalisation + ComputeMeshOperators (the matcher's eigenpairs, gradients);
//   train_step  one unsupervised step on a group of --shapes-per-step copies of the mesh (every pair in the loss):
//               forward per shape, the layer's solves, backward, gradient clipping, Adam (what TrainMatcher runs);
//   match       one inference MESH -> MESH as Match runs it: both sides (features, samples), the learned
//               functional map's point map and the ZoomOut refinement (its parts reported apart).
// Without --matcher the network is the default configuration, freshly initialised (the costs do not depend on
// the weights).
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "core/common/timer.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/normalization.h"
#include "core/model/learned_matcher.h"
#include "core/model/learned_matcher_internal.h"
#include "core/nn/torch_runtime.h"
#include "core/service/matcher_kind.h"
#include "core/spectral/mesh_operators.h"
#include "core/store/model_store.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"

namespace meshae::lab {
namespace {

struct BenchMatcherOptions {
  std::string mesh_path;
  std::string matcher_dir;
  int shapes_per_step = 4;
  int threads = 1;
  int reps = 5;
  bool json = false;
};

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

absl::StatusOr<std::shared_ptr<const LearnedMatcher>> LoadOrCreate(const std::string& dir) {
  if (dir.empty()) {
    absl::StatusOr<std::shared_ptr<LearnedMatcher>> fresh = LearnedMatcher::Create(MatcherConfig());
    if (!fresh.ok()) return fresh.status();
    return std::shared_ptr<const LearnedMatcher>(*std::move(fresh));
  }
  absl::StatusOr<std::shared_ptr<const StoredModel>> stored = LoadModelDirectory(dir);
  if (!stored.ok()) return stored.status();
  return LoadMatcherKind(**stored);
}

int RunBenchMatcher(const BenchMatcherOptions& options) {
  nn::ConfigureTorchThreads(options.threads);
  absl::StatusOr<std::shared_ptr<const LearnedMatcher>> loaded = LoadOrCreate(options.matcher_dir);
  if (!loaded.ok()) return Fail(loaded.status(), options.matcher_dir);
  const LearnedMatcher& matcher = **loaded;
  absl::StatusOr<TriMesh> mesh = ReadMesh(options.mesh_path);
  if (!mesh.ok()) return Fail(mesh.status(), options.mesh_path);

  Stopwatch operators_watch;
  if (absl::Status s = NormalizeArea(*mesh).status(); !s.ok()) return Fail(s, options.mesh_path);
  const LearnedMatchOptions match_options;
  absl::StatusOr<MeshOperators> ops = ComputeMeshOperators(*mesh, matcher.OperatorOptions(match_options, options.threads));
  if (!ops.ok()) return Fail(ops.status(), options.mesh_path);
  absl::StatusOr<MatcherShape> shape = PrepareMatcherShape(*mesh, *ops, matcher.config());
  if (!shape.ok()) return Fail(shape.status(), options.mesh_path);
  const double operators_seconds = operators_watch.Seconds();

  // A trainable copy of the network (the loaded one stays as served).
  MatcherNetwork network(matcher.config());
  torch::optim::Adam adam(network->parameters(), torch::optim::AdamOptions(1e-3));
  const std::vector<const MatcherShape*> group(options.shapes_per_step, &*shape);
  std::mt19937_64 generator(0);
  std::vector<double> train_step, match, features, raw, zoomout;
  for (int rep = 0; rep <= options.reps; ++rep) {  // rep 0: warm-up, not counted
    {
      Stopwatch watch;
      network->train();
      adam.zero_grad();
      const torch::Tensor loss = MatcherLoss(network, group, {}, &generator);
      loss.backward();
      torch::nn::utils::clip_grad_norm_(network->parameters(), 1.0);
      adam.step();
      if (rep > 0) train_step.push_back(watch.Seconds());
    }
    {
      Stopwatch watch;
      absl::StatusOr<LearnedMatch> m = matcher.Match(*mesh, *ops, *mesh, *ops, match_options);
      if (!m.ok()) return Fail(m.status(), options.mesh_path);
      if (rep > 0) {
        match.push_back(watch.Seconds());
        features.push_back(m->seconds.features);
        raw.push_back(m->seconds.raw);
        zoomout.push_back(m->seconds.zoomout);
      }
    }
  }
  const int pairs = options.shapes_per_step * (options.shapes_per_step - 1) / 2;
  const nlohmann::json out = {
      {"vertices", mesh->num_vertices()},
      {"matcher", options.matcher_dir.empty() ? nlohmann::json("default configuration, untrained")
                                              : nlohmann::json(options.matcher_dir)},
      {"config", nlohmann::json::parse(matcher.ConfigJson())},
      {"shapes_per_step", options.shapes_per_step},
      {"pairs_per_step", pairs},
      {"threads", nn::TorchThreads()},
      {"runtime", nn::DescribeTorchRuntime()},
      {"zoomout", {{"k_start", match_options.zoomout_k_start}, {"k_end", match_options.zoomout_k_end},
                   {"step", match_options.zoomout_step}, {"samples", match_options.zoomout_samples}}},
      {"seconds",
       {{"operators", operators_seconds},
        {"train_step", Median(train_step)},
        {"match", Median(match)},
        {"match_features", Median(features)},
        {"match_raw_map", Median(raw)},
        {"match_zoomout", Median(zoomout)}}}};
  if (options.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    std::printf("%lld vertices, %d threads: operators %.3f s, train step (%d shapes, %d pairs) %.3f s, match %.3f s "
                "(features %.3f, raw map %.3f, zoomout %.3f)\n",
                static_cast<long long>(mesh->num_vertices()), nn::TorchThreads(), operators_seconds,
                options.shapes_per_step, pairs, Median(train_step), Median(match), Median(features), Median(raw),
                Median(zoomout));
  }
  return kExitOk;
}

}  // namespace

void RegisterBenchMatcherCommand(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<BenchMatcherOptions>();
  CLI::App* bench = app.get_subcommand("bench");  // made by RegisterBenchDiffusionNetCommand
  CLI::App* cmd = bench->add_subcommand("matcher", "learned matcher: one training step and one match, timed");
  cmd->add_option("mesh", options->mesh_path, "mesh file")->required();
  cmd->add_option("--matcher", options->matcher_dir, "a matcher model directory (default: an untrained default one)");
  cmd->add_option("--shapes-per-step", options->shapes_per_step, "shapes of the training step (default 4)")
      ->check(CLI::Range(2, 16));
  cmd->add_option("--threads", options->threads, "LibTorch / BLAS threads (< 1: all cores)");
  cmd->add_option("--reps", options->reps, "timed repetitions (after one warm-up)")->check(CLI::Range(1, 1000));
  cmd->add_flag("--json", options->json, "print a JSON report");
  cmd->callback([options, &exit_code] { exit_code = RunBenchMatcher(*options); });
}

}  // namespace meshae::lab
