// meshae interpolate A B --model NAME --steps 5 --out-dir DIR [--version V] [--template C] [--format ply]
// A and B are mesh files or CODE.json files (by the .json extension). Writes DIR/step-000.<format> ... in order
// (t = 0 .. 1) and prints each path as it is written.
#include <cstdio>
#include <filesystem>
#include <system_error>

#include "absl/strings/str_format.h"
#include "client/cli/cli_common.h"
#include "core/mesh/mesh_io.h"

namespace meshae::cli {

using client::Client;
using client::DecodedItemData;
using client::LatentInputData;

namespace {

struct InterpolateArgs {
  std::string a, b;
  std::string model;
  int64_t version = 0;
  int steps = 5;
  std::string out_dir;
  std::string template_category;
  std::string format = "ply";
};

int RunInterpolate(const GlobalOptions& global, const InterpolateArgs& args) {
  absl::StatusOr<LatentInputData> a = ReadLatentInput(args.a);
  if (!a.ok()) return Fail("interpolate", a.status());
  absl::StatusOr<LatentInputData> b = ReadLatentInput(args.b);
  if (!b.ok()) return Fail("interpolate", b.status());
  std::error_code ec;
  std::filesystem::create_directories(args.out_dir, ec);
  if (ec) return Fail("interpolate", absl::InternalError(args.out_dir + ": " + ec.message()));
  absl::StatusOr<std::unique_ptr<Client>> client = MakeClient(global);
  if (!client.ok()) return Fail("interpolate", client.status());
  absl::Status write_status;
  absl::StatusOr<std::vector<DecodedItemData>> items = (*client)->Interpolate(
      *a, *b, args.model, args.steps, args.version, args.template_category, /*codes_only=*/false,
      [&](const DecodedItemData& item) {
        if (!write_status.ok()) return;
        const std::string path =
            (std::filesystem::path(args.out_dir) / absl::StrFormat("step-%03d.%s", item.index, args.format)).string();
        write_status = WriteMesh(path, item.mesh);
        if (write_status.ok()) std::printf("%s t=%.4f\n", path.c_str(), item.t);
        std::fflush(stdout);
      });
  if (!items.ok()) return Fail("interpolate", items.status());
  if (!write_status.ok()) return Fail("interpolate", write_status);
  return 0;
}

}  // namespace

void RegisterInterpolateCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  CLI::App* cmd = app.add_subcommand("interpolate", "decode the straight line between two meshes or codes");
  auto args = std::make_shared<InterpolateArgs>();
  cmd->add_option("a", args->a, "first input: mesh file or CODE.json")->required()->check(CLI::ExistingFile);
  cmd->add_option("b", args->b, "second input: mesh file or CODE.json")->required()->check(CLI::ExistingFile);
  cmd->add_option("--model", args->model, "model name")->required();
  cmd->add_option("--version", args->version, "model version (0: the newest)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--steps", args->steps, "number of meshes, t = 0 .. 1")->check(CLI::Range(2, 100000));
  cmd->add_option("--out-dir", args->out_dir, "directory for step-NNN meshes (created)")->required();
  cmd->add_option("--template", args->template_category, "template category (default: the one A matched)");
  cmd->add_option("--format", args->format, "output mesh format")
      ->check(CLI::IsMember({"ply", "obj", "off", "stl", "drc"}));
  cmd->callback([&global, &exit_code, args] { exit_code = RunInterpolate(global, *args); });
}

}  // namespace meshae::cli
