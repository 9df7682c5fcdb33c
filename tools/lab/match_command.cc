// meshae-lab match SRC TGT --out MAP.txt [--json]: the model-free matching of core/fmap/axiomatic_matching.h
// (WKS functional map, then ZoomOut) between two mesh files. MAP.txt gets one line per target vertex holding its
// source vertex (target_to_source, 0-based), the format the Python reference tools read and write.
//
// Also home of the matching flags and operator settings that match-eval shares (declared there), so that both
// commands match with exactly the same pipeline.
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "core/common/file_util.h"
#include "core/common/timer.h"
#include "core/fmap/axiomatic_matching.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/normalization.h"
#include "core/spectral/mesh_operators.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"
#include "tools/lab/match_settings.h"

namespace meshae::lab {

namespace {

struct MatchOptions {
  std::string source_path;
  std::string target_path;
  std::string out_path;
  bool json = false;
  int threads = 1;
  AxiomaticMatchOptions match = RecommendedAxiomaticMatchOptions();
};

struct PreparedMesh {
  TriMesh mesh;
  MeshOperators ops;
};

// Read, area-normalise (MatchAxiomatic's precondition, and what makes WKS scales comparable), operators.
absl::StatusOr<PreparedMesh> Prepare(const std::string& path, const MeshOperatorOptions& op_options) {
  PreparedMesh prepared;
  absl::StatusOr<TriMesh> mesh = ReadMesh(path);
  if (!mesh.ok()) return mesh.status();
  prepared.mesh = *std::move(mesh);
  if (absl::StatusOr<SimilarityTransform> t = NormalizeArea(prepared.mesh); !t.ok()) return t.status();
  absl::StatusOr<MeshOperators> ops = ComputeMeshOperators(prepared.mesh, op_options);
  if (!ops.ok()) return ops.status();
  prepared.ops = *std::move(ops);
  return prepared;
}

std::string FormatMap(const std::vector<int>& target_to_source) {
  std::string text;
  text.reserve(target_to_source.size() * 6);
  for (int v : target_to_source) {
    text += std::to_string(v);
    text += '\n';
  }
  return text;
}

int RunMatch(const MatchOptions& options) {
  Stopwatch total, stage;
  const MeshOperatorOptions op_options = MatchingOperatorOptions(options.match, options.threads);
  absl::StatusOr<PreparedMesh> source = Prepare(options.source_path, op_options);
  if (!source.ok()) return Fail(source.status(), options.source_path);
  absl::StatusOr<PreparedMesh> target = Prepare(options.target_path, op_options);
  if (!target.ok()) return Fail(target.status(), options.target_path);
  const double spectra_seconds = stage.Lap();

  absl::StatusOr<AxiomaticMatch> match =
      MatchAxiomatic(source->mesh, source->ops, target->mesh, target->ops, options.match);
  if (!match.ok()) return Fail(match.status(), options.source_path + " -> " + options.target_path);
  const double match_seconds = stage.Lap();  // fmap + zoomout as MatchAxiomatic times them, plus its glue
  if (absl::Status s = WriteFileAtomically(options.out_path, FormatMap(match->target_to_source)); !s.ok()) {
    return Fail(s, options.out_path);
  }
  const double write_seconds = stage.Lap();
  const double total_seconds = total.Seconds();

  if (options.json) {
    nlohmann::json out;
    out["source"] = options.source_path;
    out["target"] = options.target_path;
    out["out"] = options.out_path;
    out["source_vertices"] = source->mesh.num_vertices();
    out["target_vertices"] = target->mesh.num_vertices();
    out["options"] = MatchSettingsJson(options.match, op_options);
    out["seconds"] = {{"spectra", spectra_seconds},
                      {"fmap", match->seconds.fmap},
                      {"zoomout", match->seconds.zoomout},
                      {"match", match_seconds},
                      {"write", write_seconds},
                      {"total", total_seconds}};
    std::cout << out.dump() << "\n";
    return kExitOk;
  }
  std::printf("%s (%lld vertices) -> %s (%lld vertices)\n", options.source_path.c_str(),
              static_cast<long long>(source->mesh.num_vertices()), options.target_path.c_str(),
              static_cast<long long>(target->mesh.num_vertices()));
  std::printf("map: %zu target vertices written to %s\n", match->target_to_source.size(), options.out_path.c_str());
  std::printf("fit k = %d, ZoomOut -> %d step %d, %s, orientation weight %g\n", options.match.k_descriptor_fit,
              options.match.zoomout.k_end, options.match.zoomout.step,
              options.match.zoomout_samples > 0
                  ? ("ZoomOut on " + std::to_string(options.match.zoomout_samples) + " samples").c_str()
                  : "exact ZoomOut",
              options.match.orientation_weight);
  std::printf("seconds: spectra %.3f, fmap %.3f, zoomout %.3f, total %.3f\n", spectra_seconds, match->seconds.fmap,
              match->seconds.zoomout, total_seconds);
  return kExitOk;
}

}  // namespace

void RegisterMatchCommand(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<MatchOptions>();
  CLI::App* cmd = app.add_subcommand("match", "model-free correspondence of two meshes (WKS fmap + ZoomOut)");
  cmd->add_option("source", options->source_path, "source mesh")->required();
  cmd->add_option("target", options->target_path, "target mesh")->required();
  cmd->add_option("--out", options->out_path, "map file: per target vertex its source vertex, 0-based")
      ->required();
  cmd->add_flag("--json", options->json, "print one JSON object");
  cmd->add_option("--threads", options->threads, "eigensolver threads")->check(CLI::Range(1, 256));
  AddAxiomaticMatchFlags(cmd, options->match);
  cmd->callback([options, &exit_code] { exit_code = RunMatch(*options); });
}

}  // namespace meshae::lab
