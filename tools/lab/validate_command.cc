// meshae-lab validate MESH [--json] [--strict]: every structural and numerical problem of a mesh file, with the
// indices concerned. Exit 0 when the mesh passes the chosen policy, 1 otherwise.
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "core/mesh/mesh_io.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"

namespace meshae::lab {
namespace {

struct ValidateOptions {
  std::string mesh_path;
  bool json = false;
  bool strict = false;
};

nlohmann::json ReportJson(const MeshReport& report) {
  nlohmann::json out;
  out["vertices"] = report.num_vertices;
  out["faces"] = report.num_faces;
  out["components"] = report.num_components;
  out["boundary_edges"] = report.num_boundary_edges;
  out["topology_checked"] = report.topology_checked;
  nlohmann::json counts = nlohmann::json::object();
  for (int k = 0; k < kNumMeshIssueKinds; ++k) counts[MeshIssueKindName(static_cast<MeshIssueKind>(k))] = report.counts[k];
  out["counts"] = counts;
  nlohmann::json issues = nlohmann::json::array();
  for (const MeshIssue& issue : report.issues) {
    issues.push_back({{"kind", MeshIssueKindName(issue.kind)},
                      {"index", issue.index},
                      {"fatal", IsAlwaysFatal(issue.kind)},
                      {"detail", issue.detail}});
  }
  out["issues"] = issues;
  return out;
}

int RunValidate(const ValidateOptions& options) {
  // Read leniently so that every problem is reported, then judge with the requested policy.
  MeshReadOptions read;
  MeshReadInfo info;
  absl::StatusOr<TriMesh> mesh = ReadMesh(options.mesh_path, read, &info);
  absl::Status verdict = mesh.status();
  if (mesh.ok()) {
    verdict = ValidateMesh(*mesh, options.strict ? ValidationPolicy::Strict() : ValidationPolicy::Lenient());
  }
  const bool parsed = mesh.ok() || info.report.num_vertices > 0 || info.report.num_faces > 0;
  if (options.json) {
    nlohmann::json out;
    out["mesh"] = options.mesh_path;
    out["valid"] = verdict.ok();
    out["policy"] = options.strict ? "strict" : "lenient";
    if (!verdict.ok()) out["error"] = std::string(verdict.message());
    if (parsed) out["report"] = ReportJson(info.report);
    out["polygons_triangulated"] = info.polygons_triangulated;
    std::cout << out.dump(2) << "\n";
  } else {
    if (parsed) std::cout << options.mesh_path << ": " << FormatReport(info.report);
    if (info.polygons_triangulated) std::cout << info.polygons_triangulated << " polygon(s) triangulated\n";
    std::cout << (verdict.ok() ? "valid" : "INVALID: " + std::string(verdict.message())) << " ("
              << (options.strict ? "strict" : "lenient") << " policy)\n";
  }
  return verdict.ok() ? kExitOk : kExitFailure;
}

}  // namespace

void RegisterValidateCommand(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<ValidateOptions>();
  CLI::App* cmd = app.add_subcommand("validate", "check a mesh file and list its problems");
  cmd->add_option("mesh", options->mesh_path, "mesh file")->required();
  cmd->add_flag("--json", options->json, "print a JSON report");
  cmd->add_flag("--strict", options->strict,
                "also refuse degenerate/duplicate faces, unreferenced vertices, non-manifold parts, several components");
  cmd->callback([options, &exit_code] { exit_code = RunValidate(*options); });
}

}  // namespace meshae::lab
