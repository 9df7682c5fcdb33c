// meshae decode CODE.json --out MESH [--template C] [--denormalize] [--position-bits B]
// The template defaults to the one recorded in CODE.json (the template Encode matched the mesh to), else the
// model's first. --denormalize maps the output back into the input's frame with the normalisation in CODE.json.
#include <cstdio>

#include "client/cli/cli_common.h"
#include "core/mesh/mesh_io.h"

namespace meshae::cli {

using client::Client;
using client::CodeFile;
using client::DecodeResult;
using client::Normalization;
using client::ReadCodeFile;

namespace {

struct DecodeArgs {
  std::string code;
  std::string out;
  std::string template_category;
  bool denormalize = false;
  int position_bits = 0;
};

int RunDecode(const GlobalOptions& global, const DecodeArgs& args) {
  if (absl::StatusOr<MeshFormat> format = MeshFormatFromPath(args.out); !format.ok()) {
    return Fail("decode", format.status());
  }
  absl::StatusOr<CodeFile> file = ReadCodeFile(args.code);
  if (!file.ok()) return Fail("decode", file.status());
  std::optional<Normalization> normalization;
  if (args.denormalize) {
    if (!file->normalization) {
      return Fail("decode", absl::InvalidArgumentError(args.code + " holds no normalization for --denormalize"));
    }
    normalization = file->normalization;
  }
  const std::string category = args.template_category.empty() ? file->template_category : args.template_category;
  absl::StatusOr<std::unique_ptr<Client>> client = MakeClient(global);
  if (!client.ok()) return Fail("decode", client.status());
  absl::StatusOr<DecodeResult> result = (*client)->Decode(file->code, category, normalization, args.position_bits);
  if (!result.ok()) return Fail("decode " + args.code, result.status());
  if (absl::Status s = WriteMesh(args.out, result->mesh); !s.ok()) return Fail("decode", s);
  std::printf("mesh: %s (template %s, %lld vertices, %lld faces)\n", args.out.c_str(),
              result->template_category.c_str(), static_cast<long long>(result->mesh.num_vertices()),
              static_cast<long long>(result->mesh.num_faces()));
  return 0;
}

}  // namespace

void RegisterDecodeCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  CLI::App* cmd = app.add_subcommand("decode", "decode a latent code (CODE.json) onto a template mesh");
  auto args = std::make_shared<DecodeArgs>();
  cmd->add_option("code", args->code, "CODE.json (written by encode)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", args->out, "mesh file to write; format by extension (.off .obj .ply .stl .drc)")
      ->required();
  cmd->add_option("--template", args->template_category,
                  "template category (default: the one in CODE.json, else the model's first)");
  cmd->add_flag("--denormalize", args->denormalize, "undo the normalisation stored in CODE.json");
  cmd->add_option("--position-bits", args->position_bits, "Draco quantisation of the reply (0: server default)")
      ->check(CLI::Range(0, 30));
  cmd->callback([&global, &exit_code, args] { exit_code = RunDecode(global, *args); });
}

}  // namespace meshae::cli
