// meshae-lab bench diffusionnet MESH [--width 128] [--blocks 4] [--out 22] [--threads 1] [--reps 5] [--json]:
// DiffusionNet (core/nn) timings on one mesh, the same measurements as the Python reference
// (/work/shared/reference/diffnet_ref.py) so that the two can be compared as ratios:
//   operators   area normalisation + ComputeMeshOperators (k_eig 128, gradients) + ToOperatorTensors;
//   forward     one forward pass under NoGradGuard (median of --reps, after one warm-up);
//   train_step  forward, MSE against a fixed random target, backward, Adam step (median of --reps, after warm-up);
//               --dropout P puts dropout in the blocks' MLPs (train step only: the forward is inference).
// --matmul-precision bfloat16 runs the blocks' products in bfloat16 (core/nn/matmul_precision.h).
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/csrc/autograd/profiler_legacy.h>
#include <torch/torch.h>

#include "core/common/timer.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/normalization.h"
#include "core/nn/diffusion_net.h"
#include "core/nn/matmul_precision.h"
#include "core/nn/operator_tensors.h"
#include "core/nn/torch_runtime.h"
#include "core/spectral/mesh_operators.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"
#include "tools/lab/model_settings.h"

namespace meshae::lab {
namespace {

struct BenchDiffusionNetOptions {
  std::string mesh_path;
  int width = 128;
  int blocks = 4;
  int out = 22;
  int threads = 1;
  int reps = 5;
  int k_eig = 128;
  bool json = false;
  double dropout = 0;   // > 0: dropout with this probability in the train step (inference never drops)
  nn::MatmulPrecision matmul_precision = nn::MatmulPrecision::kFloat32;
  std::string profile;  // chrome trace of one extra forward + train step (LibTorch's legacy profiler)
};

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int RunBenchDiffusionNet(const BenchDiffusionNetOptions& options) {
  nn::ConfigureTorchThreads(options.threads);
  nn::LogTorchRuntime();
  nn::SetDefaultMatmulPrecision(options.matmul_precision);
  absl::StatusOr<TriMesh> mesh = ReadMesh(options.mesh_path);
  if (!mesh.ok()) return Fail(mesh.status(), options.mesh_path);

  Stopwatch operators_watch;
  if (absl::Status s = NormalizeArea(*mesh).status(); !s.ok()) return Fail(s, options.mesh_path);
  MeshOperatorOptions op_options;
  op_options.k_eig = std::min<int64_t>(options.k_eig, mesh->num_vertices() - 1);
  op_options.compute_gradients = true;
  absl::StatusOr<MeshOperators> ops = ComputeMeshOperators(*mesh, op_options);
  if (!ops.ok()) return Fail(ops.status(), options.mesh_path);
  absl::StatusOr<nn::OperatorTensors> tensors = nn::ToOperatorTensors(*ops, ops->k());
  if (!tensors.ok()) return Fail(tensors.status(), options.mesh_path);
  const double operators_seconds = operators_watch.Seconds();

  torch::manual_seed(0);
  nn::DiffusionNetOptions net_options;
  net_options.in_channels = 3;
  net_options.out_channels = options.out;
  net_options.width = options.width;
  net_options.blocks = options.blocks;
  net_options.dropout = options.dropout > 0;
  net_options.dropout_probability = options.dropout;
  nn::DiffusionNet net(net_options);
  torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(1e-3));
  const torch::Tensor xyz = nn::ToTensor(mesh->V);
  const torch::Tensor target = torch::randn({mesh->num_vertices(), options.out});

  std::vector<double> forward, train_step;
  for (int rep = 0; rep <= options.reps; ++rep) {  // rep 0: warm-up, not counted
    {
      Stopwatch watch;
      torch::NoGradGuard no_grad;
      net->eval();
      const torch::Tensor y = net->forward(xyz, *tensors);
      (void)y.data_ptr<float>();
      if (rep > 0) forward.push_back(watch.Seconds());
    }
    {
      Stopwatch watch;
      net->train();
      adam.zero_grad();
      const torch::Tensor loss = torch::mse_loss(net->forward(xyz, *tensors), target);
      loss.backward();
      adam.step();
      if (rep > 0) train_step.push_back(watch.Seconds());
    }
  }

  if (!options.profile.empty()) {
    torch::autograd::profiler::RecordProfile guard(options.profile);
    {
      torch::NoGradGuard no_grad;
      net->eval();
      net->forward(xyz, *tensors);
    }
    net->train();
    adam.zero_grad();
    torch::mse_loss(net->forward(xyz, *tensors), target).backward();
    adam.step();
  }

  const nlohmann::json out = {
      {"vertices", mesh->num_vertices()},
      {"parameters", nn::CountParameters(*net)},
      {"threads", nn::TorchThreads()},
      {"dropout", options.dropout},
      {"matmul_precision", nn::MatmulPrecisionName(options.matmul_precision)},
      {"k_eig", ops->k()},
      {"runtime", nn::DescribeTorchRuntime()},
      {"seconds",
       {{"operators", operators_seconds}, {"forward", Median(forward)}, {"train_step", Median(train_step)}}}};
  if (options.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    std::printf("%lld vertices, %lld parameters, %d threads, %s products: operators %.3f s, forward %.4f s, train "
                "step %.4f s\n",
                static_cast<long long>(mesh->num_vertices()), static_cast<long long>(nn::CountParameters(*net)),
                nn::TorchThreads(), std::string(nn::MatmulPrecisionName(options.matmul_precision)).c_str(), operators_seconds,
                Median(forward), Median(train_step));
  }
  return kExitOk;
}

}  // namespace

void RegisterBenchDiffusionNetCommand(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<BenchDiffusionNetOptions>();
  // `bench` is a group of micro-benchmarks (sub-subcommands); `bench-encode` is a separate top-level command.
  CLI::App* bench = app.add_subcommand("bench", "micro-benchmarks of the core (bench diffusionnet ...)");
  bench->require_subcommand(1);
  CLI::App* cmd = bench->add_subcommand("diffusionnet", "DiffusionNet operators, forward and train-step timings");
  cmd->add_option("mesh", options->mesh_path, "mesh file")->required();
  cmd->add_option("--width", options->width, "channels C")->check(CLI::Range(1, 4096));
  cmd->add_option("--blocks", options->blocks, "blocks N")->check(CLI::Range(1, 64));
  cmd->add_option("--out", options->out, "output channels")->check(CLI::Range(1, 4096));
  cmd->add_option("--threads", options->threads, "LibTorch / BLAS threads (< 1: all cores)");
  cmd->add_option("--reps", options->reps, "timed repetitions (after one warm-up)")->check(CLI::Range(1, 1000));
  cmd->add_option("--k-eig", options->k_eig, "eigenpairs")->check(CLI::Range(1, 1024));
  cmd->add_option("--dropout", options->dropout, "dropout probability of the train step (default 0: none)")
      ->check(CLI::Range(0.0, 0.99));
  AddMatmulPrecisionOption(cmd, &options->matmul_precision);
  cmd->add_option("--profile", options->profile, "write a chrome trace of one forward + train step to this file");
  cmd->add_flag("--json", options->json, "print a JSON report");
  cmd->callback([options, &exit_code] { exit_code = RunBenchDiffusionNet(*options); });
}

}  // namespace meshae::lab
