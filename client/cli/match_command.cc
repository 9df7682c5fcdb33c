// meshae match SRC TGT --out MAP.txt [--model NAME [--version V]] [--method axiomatic|learned] [--fmap-out C.txt]
// MAP.txt: one line per target vertex holding its source vertex (0-based), the format meshae-lab match writes.
// The meshes are uploaded with their vertex order kept (Draco sequential encoding), so the map indexes the files.
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "client/cli/cli_common.h"
#include "core/common/file_util.h"
#include "core/mesh/mesh_io.h"

namespace meshae::cli {

using client::Client;
using client::MatchResultData;

namespace {

struct MatchArgs {
  std::string source, target, out, model, fmap_out, method;
  int64_t version = 0;
};

int RunMatch(const GlobalOptions& global, const MatchArgs& args) {
  absl::StatusOr<TriMesh> source = ReadMesh(args.source);
  if (!source.ok()) return Fail("match", source.status());
  absl::StatusOr<TriMesh> target = ReadMesh(args.target);
  if (!target.ok()) return Fail("match", target.status());
  absl::StatusOr<std::unique_ptr<Client>> client = MakeClient(global);
  if (!client.ok()) return Fail("match", client.status());
  absl::StatusOr<MatchResultData> match =
      (*client)->Match(*source, *target, args.model, args.version, !args.fmap_out.empty(), args.method);
  if (!match.ok()) return Fail("match", match.status());
  std::string text;
  text.reserve(match->target_to_source.size() * 6);
  for (int v : match->target_to_source) absl::StrAppend(&text, v, "\n");
  if (absl::Status s = WriteFileAtomically(args.out, text); !s.ok()) return Fail("match", s);
  if (!args.fmap_out.empty()) {
    std::string c;
    for (int r = 0; r < match->fmap_rows; ++r) {
      for (int k = 0; k < match->fmap_cols; ++k) {
        absl::StrAppend(&c, k ? " " : "", match->C_source_to_target[static_cast<size_t>(r) * match->fmap_cols + k]);
      }
      c += "\n";
    }
    if (absl::Status s = WriteFileAtomically(args.fmap_out, c); !s.ok()) return Fail("match", s);
  }
  std::printf("map: %zu target vertices written to %s (%s, score %.4g, %.3f s)\n", match->target_to_source.size(),
              args.out.c_str(), match->method.c_str(), match->quality.score, match->seconds);
  return 0;
}

}  // namespace

void RegisterMatchCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  CLI::App* cmd = app.add_subcommand("match", "point-to-point map between two meshes (no model needed)");
  auto args = std::make_shared<MatchArgs>();
  cmd->add_option("source", args->source, "source mesh file")->required()->check(CLI::ExistingFile);
  cmd->add_option("target", args->target, "target mesh file")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", args->out, "map file: the source vertex of each target vertex, one per line")
      ->required();
  cmd->add_option("--model", args->model,
                  "match with this model's learned matcher when it has one (a matcher model; default: axiomatic "
                  "matching, no model)");
  cmd->add_option("--method", args->method,
                  "axiomatic or learned (default: learned when the model has a matcher, else axiomatic)");
  cmd->add_option("--version", args->version, "model version (0: the newest)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--fmap-out", args->fmap_out, "also write C_source_to_target (rows of space-separated floats)");
  cmd->callback([&global, &exit_code, args] { exit_code = RunMatch(global, *args); });
}

}  // namespace meshae::cli
