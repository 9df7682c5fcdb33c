// meshae encode MESH --model NAME [--version V] [--template CATEGORY] --out CODE.json
#include <cstdio>

#include "client/cli/cli_common.h"

namespace meshae::cli {

using client::Client;
using client::CodeFile;
using client::EncodeResult;
using client::WriteCodeFile;

namespace {

struct EncodeArgs {
  std::string mesh;
  std::string model;
  int64_t version = 0;
  std::string template_category;
  std::string out;
};

int RunEncode(const GlobalOptions& global, const EncodeArgs& args) {
  absl::StatusOr<std::unique_ptr<Client>> client = MakeClient(global);
  if (!client.ok()) return Fail("encode", client.status());
  absl::StatusOr<EncodeResult> result =
      (*client)->EncodeFile(args.mesh, args.model, args.version, args.template_category);
  if (!result.ok()) return Fail("encode " + args.mesh, result.status());
  CodeFile file;
  file.code = result->code;
  file.template_category = result->template_category;
  file.normalization = result->normalization;
  if (absl::Status s = WriteCodeFile(args.out, file); !s.ok()) return Fail("encode", s);
  std::printf("code: %s (model %s v%lld, %dx%d) template %s, %lld vertices, match score %.4g, %.3f s%s\n",
              args.out.c_str(), result->code.model.c_str(), static_cast<long long>(result->code.model_version),
              result->code.rows, result->code.cols, result->template_category.c_str(),
              static_cast<long long>(result->vertices), result->quality.score, result->timings.total,
              result->timings.operators_cached ? " (operators cached)" : "");
  return 0;
}

}  // namespace

void RegisterEncodeCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  CLI::App* cmd = app.add_subcommand("encode", "encode a mesh file into a latent code (CODE.json)");
  auto args = std::make_shared<EncodeArgs>();
  cmd->add_option("mesh", args->mesh, "mesh file (.off .obj .ply .stl .drc)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--model", args->model, "model name")->required();
  cmd->add_option("--version", args->version, "model version (0: the newest)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--template", args->template_category, "template category (default: the best match)");
  cmd->add_option("--out", args->out, "CODE.json to write")->required();
  cmd->callback([&global, &exit_code, args] { exit_code = RunEncode(global, *args); });
}

}  // namespace meshae::cli
