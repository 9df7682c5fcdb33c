// meshae-lab convert IN OUT: any supported mesh format to any other, chosen by extension.
#include <cstdio>
#include <memory>
#include <string>

#include "core/mesh/mesh_io.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"

namespace meshae::lab {
namespace {

struct ConvertOptions {
  std::string input, output;
  bool binary = false;
  int draco_bits = DracoEncodeOptions{}.position_quantization_bits;
  int draco_level = DracoEncodeOptions{}.compression_level;
};

int RunConvert(const ConvertOptions& options) {
  MeshReadInfo info;
  absl::StatusOr<TriMesh> mesh = ReadMesh(options.input, {}, &info);
  if (!mesh.ok()) return Fail(mesh.status());
  MeshWriteOptions write;
  write.binary = options.binary;
  write.draco.position_quantization_bits = options.draco_bits;
  write.draco.compression_level = options.draco_level;
  if (absl::Status s = WriteMesh(options.output, *mesh, write); !s.ok()) return Fail(s);
  std::printf("%s -> %s: %lld vertices, %lld faces%s\n", options.input.c_str(), options.output.c_str(),
              static_cast<long long>(mesh->num_vertices()), static_cast<long long>(mesh->num_faces()),
              info.polygons_triangulated ? " (polygons triangulated)" : "");
  absl::StatusOr<MeshFormat> format = MeshFormatFromPath(options.output);
  if (format.ok() && *format == MeshFormat::kDraco) {
    std::printf("Draco quantisation: %d bits, max coordinate error %.3g\n", options.draco_bits,
                DracoQuantizationErrorBound(*mesh, options.draco_bits));
  }
  return kExitOk;
}

}  // namespace

void RegisterConvertCommand(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<ConvertOptions>();
  CLI::App* cmd = app.add_subcommand("convert", "convert a mesh between formats (by extension)");
  cmd->add_option("input", options->input, "input mesh")->required();
  cmd->add_option("output", options->output, "output mesh")->required();
  cmd->add_flag("--binary", options->binary, "binary PLY/STL instead of ascii");
  cmd->add_option("--draco-bits", options->draco_bits, "Draco position quantisation bits")->check(CLI::Range(1, 30));
  cmd->add_option("--draco-level", options->draco_level, "Draco compression level 0-10")->check(CLI::Range(0, 10));
  cmd->callback([options, &exit_code] { exit_code = RunConvert(*options); });
}

}  // namespace meshae::lab
