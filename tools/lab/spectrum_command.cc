// meshae-lab spectrum MESH [--k 128] [--json]: the Laplacian, eigenbasis and DiffusionNet operators of a mesh,
// with per-stage timings (the figures docs/benchmarks.md tracks).
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "core/common/timer.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/normalization.h"
#include "core/spectral/descriptors.h"
#include "core/spectral/mesh_operators.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"

namespace meshae::lab {
namespace {

struct SpectrumOptions {
  std::string mesh_path;
  int k = 128;
  bool json = false;
  bool normalize = true;
  bool descriptors = false;
  int threads = 1;
  int slice_size = EigensolverOptions{}.slice_size;
  std::string method = "block";  // block | spectra | sliced
};

int RunSpectrum(const SpectrumOptions& options) {
  Stopwatch total, stage;
  absl::StatusOr<TriMesh> mesh = ReadMesh(options.mesh_path);
  if (!mesh.ok()) return Fail(mesh.status());
  if (options.normalize) {
    if (absl::StatusOr<SimilarityTransform> t = NormalizeArea(*mesh); !t.ok()) return Fail(t.status(), options.mesh_path);
  }
  const double load_seconds = stage.Lap();

  MeshOperatorOptions op_options;
  op_options.k_eig = options.k;
  op_options.eigensolver.threads = options.threads;
  op_options.eigensolver.slice_size = options.slice_size;
  op_options.eigensolver.block_lanczos = options.method == "block";
  if (options.method == "sliced" && options.slice_size == 0) op_options.eigensolver.slice_size = 32;
  if (options.method != "sliced") op_options.eigensolver.slice_size = 0;
  MeshOperatorTimings timings;
  absl::StatusOr<MeshOperators> ops = ComputeMeshOperators(*mesh, op_options, &timings);
  if (!ops.ok()) return Fail(ops.status(), options.mesh_path);
  const double total_seconds = total.Seconds();  // the benchmarked pipeline ends here
  const double orthonormality = OrthonormalityError(ops->evecs, ops->mass);

  double descriptor_seconds = 0;
  Eigen::Index hks_columns = 0, wks_columns = 0;
  if (options.descriptors) {
    stage.Reset();
    absl::StatusOr<Eigen::MatrixXd> hks = HeatKernelSignature(ops->evals, ops->evecs, ops->mass);
    absl::StatusOr<Eigen::MatrixXd> wks = WaveKernelSignature(ops->evals, ops->evecs, ops->mass);
    if (!hks.ok()) return Fail(hks.status(), options.mesh_path);
    if (!wks.ok()) return Fail(wks.status(), options.mesh_path);
    hks_columns = hks->cols();
    wks_columns = wks->cols();
    descriptor_seconds = stage.Lap();
  }

  if (options.json) {
    nlohmann::json out;
    out["mesh"] = options.mesh_path;
    out["vertices"] = mesh->num_vertices();
    out["faces"] = mesh->num_faces();
    out["k"] = ops->k();
    out["eigenvalues"] = std::vector<double>(ops->evals.data(), ops->evals.data() + ops->evals.size());
    out["orthonormality_error"] = orthonormality;
    out["seconds"] = {{"load", load_seconds},
                      {"laplacian", timings.laplacian},
                      {"eigensolve", timings.eigensolve},
                      {"operators", timings.operators},
                      {"total", total_seconds}};
    if (options.descriptors) {
      out["descriptors"] = {{"hks_columns", hks_columns}, {"wks_columns", wks_columns}, {"seconds", descriptor_seconds}};
    }
    std::cout << out.dump() << "\n";
    return kExitOk;
  }
  std::printf("%s: %lld vertices, %lld faces\n", options.mesh_path.c_str(),
              static_cast<long long>(mesh->num_vertices()), static_cast<long long>(mesh->num_faces()));
  std::printf("k = %d eigenpairs, lambda in [%.6g, %.6g], max |Phi^T M Phi - I| = %.2e\n", ops->k(), ops->evals(0),
              ops->evals(ops->k() - 1), orthonormality);
  std::printf("first eigenvalues:");
  for (int i = 0; i < std::min(ops->k(), 8); ++i) std::printf(" %.6g", ops->evals(i));
  std::printf("\nseconds: load %.3f, laplacian %.3f, eigensolve %.3f, operators %.3f, total %.3f\n", load_seconds,
              timings.laplacian, timings.eigensolve, timings.operators, total_seconds);
  if (options.descriptors) {
    std::printf("descriptors: HKS %lld columns, WKS %lld columns in %.3f s\n", static_cast<long long>(hks_columns),
                static_cast<long long>(wks_columns), descriptor_seconds);
  }
  return kExitOk;
}

}  // namespace

void RegisterSpectrumCommand(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<SpectrumOptions>();
  CLI::App* cmd = app.add_subcommand("spectrum", "Laplacian, eigenbasis and DiffusionNet operators of a mesh");
  cmd->add_option("mesh", options->mesh_path, "mesh file (.off .obj .ply .stl .drc)")->required();
  cmd->add_option("--k", options->k, "number of eigenpairs")->check(CLI::Range(1, 4096));
  cmd->add_flag("--json", options->json, "print one JSON object");
  cmd->add_flag("!--no-normalize", options->normalize, "skip the area normalisation (not recommended)");
  cmd->add_flag("--descriptors", options->descriptors, "also compute HKS and WKS descriptors");
  cmd->add_option("--threads", options->threads, "eigensolver threads")->check(CLI::Range(1, 256));
  cmd->add_option("--method", options->method, "eigensolver: block (block Lanczos), spectra, sliced")
      ->check(CLI::IsMember({"block", "spectra", "sliced"}));
  cmd->add_option("--slice-size", options->slice_size, "eigenpairs per slice for --method sliced (default 32)")
      ->check(CLI::Range(0, 4096));
  cmd->callback([options, &exit_code] { exit_code = RunSpectrum(*options); });
}

}  // namespace meshae::lab
