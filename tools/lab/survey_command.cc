// meshae-lab survey DIR [--k 128] [--json]: validates every mesh of a collection, computes its spectrum,
// DiffusionNet operators and descriptors, and prints one line per mesh plus a summary. The demo's main job, and a
// quick health check of a dataset before training on it. Exit 1 when any mesh fails.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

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

namespace fs = std::filesystem;

struct SurveyOptions {
  std::string directory;
  int k = 128;
  bool json = false;
  int threads = 1;
};

struct SurveyRow {
  std::string name;
  std::string error;  // empty when the mesh went through
  MeshReport report;
  bool strict_ok = false;
  double lambda_1 = 0, lambda_k = 0, orthonormality = 0, seconds = 0;
  Eigen::Index hks = 0, wks = 0;
};

std::vector<fs::path> MeshFiles(const fs::path& dir) {
  std::vector<fs::path> files;
  const std::vector<std::string> extensions = SupportedMeshExtensions();
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    if (std::find(extensions.begin(), extensions.end(), ext) != extensions.end()) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

SurveyRow SurveyOne(const fs::path& path, const fs::path& root, const SurveyOptions& options) {
  SurveyRow row;
  row.name = fs::relative(path, root).string();
  Stopwatch watch;
  MeshReadInfo info;
  absl::StatusOr<TriMesh> mesh = ReadMesh(path.string(), {}, &info);
  row.report = info.report;
  if (!mesh.ok()) {
    row.error = std::string(mesh.status().message());
    return row;
  }
  row.strict_ok = ValidateMesh(*mesh, ValidationPolicy::Strict()).ok();
  if (absl::StatusOr<SimilarityTransform> t = NormalizeArea(*mesh); !t.ok()) {
    row.error = std::string(t.status().message());
    return row;
  }
  MeshOperatorOptions op_options;
  op_options.k_eig = static_cast<int>(std::min<int64_t>(options.k, mesh->num_vertices() - 1));
  op_options.eigensolver.threads = options.threads;
  absl::StatusOr<MeshOperators> ops = ComputeMeshOperators(*mesh, op_options);
  if (!ops.ok()) {
    row.error = std::string(ops.status().message());
    return row;
  }
  absl::StatusOr<Eigen::MatrixXd> hks = HeatKernelSignature(ops->evals, ops->evecs, ops->mass);
  absl::StatusOr<Eigen::MatrixXd> wks = WaveKernelSignature(ops->evals, ops->evecs, ops->mass);
  if (!hks.ok() || !wks.ok()) {
    row.error = std::string((hks.ok() ? wks.status() : hks.status()).message());
    return row;
  }
  row.lambda_1 = ops->k() > 1 ? ops->evals(1) : 0;
  row.lambda_k = ops->evals(ops->k() - 1);
  row.orthonormality = OrthonormalityError(ops->evecs, ops->mass);
  row.hks = hks->cols();
  row.wks = wks->cols();
  row.seconds = watch.Seconds();
  return row;
}

int RunSurvey(const SurveyOptions& options) {
  const fs::path root(options.directory);
  std::error_code ec;
  if (!fs::is_directory(root, ec)) return Fail(absl::NotFoundError(options.directory + " is not a directory"));
  const std::vector<fs::path> files = MeshFiles(root);
  if (files.empty()) return Fail(absl::NotFoundError("no mesh files under " + options.directory));

  Stopwatch total;
  std::vector<SurveyRow> rows;
  int failures = 0, not_strict = 0;
  if (!options.json) {
    std::printf("%-28s %7s %7s %4s %5s %6s %9s %10s %9s %7s\n", "mesh", "verts", "faces", "cc", "bnd", "strict",
                "lambda_1", "lambda_k", "orth_err", "sec");
  }
  for (const fs::path& path : files) {
    SurveyRow row = SurveyOne(path, root, options);
    if (!row.error.empty()) ++failures;
    if (row.error.empty() && !row.strict_ok) ++not_strict;
    if (!options.json) {
      if (row.error.empty()) {
        std::printf("%-28s %7lld %7lld %4d %5lld %6s %9.4g %10.5g %9.1e %7.3f\n", row.name.c_str(),
                    static_cast<long long>(row.report.num_vertices), static_cast<long long>(row.report.num_faces),
                    row.report.num_components, static_cast<long long>(row.report.num_boundary_edges),
                    row.strict_ok ? "yes" : "no", row.lambda_1, row.lambda_k, row.orthonormality, row.seconds);
      } else {
        std::printf("%-28s FAILED: %s\n", row.name.c_str(), row.error.c_str());
      }
      std::fflush(stdout);
    }
    rows.push_back(std::move(row));
  }
  const double seconds = total.Seconds();

  if (options.json) {
    nlohmann::json out;
    out["directory"] = options.directory;
    out["meshes"] = rows.size();
    out["failures"] = failures;
    out["seconds"] = seconds;
    nlohmann::json list = nlohmann::json::array();
    for (const SurveyRow& r : rows) {
      nlohmann::json j = {{"mesh", r.name}, {"vertices", r.report.num_vertices}, {"faces", r.report.num_faces}};
      if (r.error.empty()) {
        j.update({{"components", r.report.num_components},
                  {"boundary_edges", r.report.num_boundary_edges},
                  {"strict_valid", r.strict_ok},
                  {"lambda_1", r.lambda_1},
                  {"lambda_k", r.lambda_k},
                  {"orthonormality_error", r.orthonormality},
                  {"hks_columns", r.hks},
                  {"wks_columns", r.wks},
                  {"seconds", r.seconds}});
      } else {
        j["error"] = r.error;
      }
      list.push_back(j);
    }
    out["results"] = list;
    std::cout << out.dump(2) << "\n";
  } else {
    int64_t min_v = INT64_MAX, max_v = 0;
    double max_orth = 0, spectrum_seconds = 0;
    for (const SurveyRow& r : rows) {
      if (!r.error.empty()) continue;
      min_v = std::min(min_v, r.report.num_vertices);
      max_v = std::max(max_v, r.report.num_vertices);
      max_orth = std::max(max_orth, r.orthonormality);
      spectrum_seconds += r.seconds;
    }
    const int ok = static_cast<int>(rows.size()) - failures;
    std::printf("\nsummary: %zu meshes, %d processed, %d failed, %d not strictly clean\n", rows.size(), ok, failures,
                not_strict);
    if (ok > 0) {
      std::printf("vertices %lld-%lld; k = %d eigenpairs + HKS/WKS per mesh; max |Phi^T M Phi - I| = %.1e\n",
                  static_cast<long long>(min_v), static_cast<long long>(max_v), options.k, max_orth);
      std::printf("%.2f s in all, %.3f s per mesh\n", seconds, spectrum_seconds / ok);
    }
  }
  return failures == 0 ? kExitOk : kExitFailure;
}

}  // namespace

void RegisterSurveyCommand(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<SurveyOptions>();
  CLI::App* cmd = app.add_subcommand("survey", "validate + spectrum + descriptors for every mesh under a directory");
  cmd->add_option("directory", options->directory, "collection directory (searched recursively)")->required();
  cmd->add_option("--k", options->k, "eigenpairs per mesh")->check(CLI::Range(2, 4096));
  cmd->add_flag("--json", options->json, "print a JSON report");
  cmd->add_option("--threads", options->threads, "eigensolver threads")->check(CLI::Range(1, 256));
  cmd->callback([options, &exit_code] { exit_code = RunSurvey(*options); });
}

}  // namespace meshae::lab
