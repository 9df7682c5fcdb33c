// meshae-lab render --input IN --reconstruction REC [--truth TRUTH] --out FIG.png: a figure for a report, drawn
// offscreen by core/render. Panels left to right: the input mesh, the reconstruction, and (with --truth) the
// reconstruction coloured by its per-vertex error against the truth, with a colour bar. Input and
// reconstruction are drawn at one scale (their joint bounding box), so they can be compared by eye.
//
// The error is the paper's metric per vertex: both the reconstruction and the truth (the truth on the template's
// vertices, so with the reconstruction's vertex count) are mapped into [-1, 1] with the truth's bounding box
// (uniform scaling, core/mesh/normalization.h), and the error is the squared distance. The colour scale runs
// from 0 to --max-error (default: the 99th percentile, so that a few outliers do not wash out the map).
// stdout: one line of JSON {"out", "panels", "max_error", "mean_error"} (errors null without --truth).
#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/normalization.h"
#include "core/render/color_map.h"
#include "core/render/png_writer.h"
#include "core/render/rasterizer.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"

namespace meshae::lab {
namespace {

struct RenderCommandOptions {
  std::string input, reconstruction, truth, out;
  std::string view = "front";
  double yaw_offset = 0.0, pitch = 0.0;
  int width = 512, height = 640;
  double max_error = 0.0;  // <= 0: the 99th percentile
};

struct VertexErrors {
  std::vector<double> squared;  // per reconstruction vertex
  double mean = 0.0;
  double p99 = 0.0;
};

absl::StatusOr<VertexErrors> ErrorsAgainstTruth(const TriMesh& reconstruction, const TriMesh& truth) {
  if (truth.num_vertices() != reconstruction.num_vertices()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "the truth has %d vertices but the reconstruction %d (the truth must be on the template's vertices)",
        truth.num_vertices(), reconstruction.num_vertices()));
  }
  const BoundingBox box = BoundsOf({&truth.V});
  const VertexMatrix r = BoxNormalize(reconstruction.V, box), t = BoxNormalize(truth.V, box);
  VertexErrors errors;
  errors.squared.resize(r.rows());
  double sum = 0.0;
  for (int64_t v = 0; v < r.rows(); ++v) {
    errors.squared[v] = (r.row(v) - t.row(v)).squaredNorm();
    sum += errors.squared[v];
  }
  errors.mean = sum / static_cast<double>(r.rows());
  std::vector<double> sorted = errors.squared;
  const size_t k = static_cast<size_t>(std::floor(0.99 * (sorted.size() - 1)));
  std::nth_element(sorted.begin(), sorted.begin() + k, sorted.end());
  errors.p99 = sorted[k];
  return errors;
}

int RunRender(const RenderCommandOptions& options) {
  absl::StatusOr<double> yaw = YawForView(options.view);
  if (!yaw.ok()) return Fail(yaw.status());
  if (!std::isfinite(options.max_error) || options.max_error < 0.0) {
    return Fail(absl::InvalidArgumentError(absl::StrFormat(
        "--max-error %g must be positive (0 or omitted: the 99th percentile)", options.max_error)));
  }
  absl::StatusOr<TriMesh> input = ReadMesh(options.input);
  if (!input.ok()) return Fail(input.status(), "input");
  absl::StatusOr<TriMesh> reconstruction = ReadMesh(options.reconstruction);
  if (!reconstruction.ok()) return Fail(reconstruction.status(), "reconstruction");

  RenderOptions render;
  render.width = options.width;
  render.height = options.height;
  render.yaw_degrees = *yaw + options.yaw_offset;
  render.pitch_degrees = options.pitch;
  render.frame_box = BoundsOf({&input->V, &reconstruction->V});

  std::vector<Image> panels;
  for (const TriMesh* mesh : {&*input, &*reconstruction}) {
    absl::StatusOr<Image> panel = RenderMesh(*mesh, {}, render);
    if (!panel.ok()) return Fail(panel.status(), mesh == &*input ? "input" : "reconstruction");
    panels.push_back(*std::move(panel));
  }
  const int mesh_panels_without_truth = static_cast<int>(panels.size());

  nlohmann::json summary;
  summary["out"] = options.out;
  summary["max_error"] = nullptr;
  summary["mean_error"] = nullptr;
  if (!options.truth.empty()) {
    absl::StatusOr<TriMesh> truth = ReadMesh(options.truth);
    if (!truth.ok()) return Fail(truth.status(), "truth");
    absl::StatusOr<VertexErrors> errors = ErrorsAgainstTruth(*reconstruction, *truth);
    if (!errors.ok()) return Fail(errors.status());
    const double scale = options.max_error > 0.0 ? options.max_error : errors->p99;
    std::vector<Rgb> colors(errors->squared.size());
    for (size_t v = 0; v < colors.size(); ++v) colors[v] = Viridis(scale > 0.0 ? errors->squared[v] / scale : 0.0);
    absl::StatusOr<Image> panel = RenderMesh(*reconstruction, colors, render);
    if (!panel.ok()) return Fail(panel.status(), "error map");
    panels.push_back(*std::move(panel));
    ColorBarOptions bar;
    bar.height = options.height;
    bar.margin = std::max(16, options.height / 20);
    bar.min_value = 0.0;
    bar.max_value = scale;
    absl::StatusOr<Image> strip = ColorBar(bar);
    if (!strip.ok()) return Fail(strip.status(), "colour bar");
    panels.push_back(*std::move(strip));
    summary["max_error"] = scale;
    summary["mean_error"] = errors->mean;
  }
  summary["panels"] = options.truth.empty() ? mesh_panels_without_truth : mesh_panels_without_truth + 1;

  if (absl::Status s = WritePng(HStack(panels, render.background), options.out); !s.ok()) return Fail(s, options.out);
  std::cout << summary.dump() << "\n";
  return kExitOk;
}

}  // namespace

void RegisterRenderCommand(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<RenderCommandOptions>();
  CLI::App* cmd = app.add_subcommand("render", "draw input, reconstruction and per-vertex error map into a PNG");
  cmd->add_option("--input", options->input, "input mesh")->required();
  cmd->add_option("--reconstruction", options->reconstruction, "reconstructed mesh")->required();
  cmd->add_option("--truth", options->truth,
                  "ground truth on the reconstruction's vertices; adds the error panel and colour bar");
  cmd->add_option("--out", options->out, "output PNG")->required();
  cmd->add_option("--view", options->view, "front (along -z, y up) or side (along -x)")
      ->check(CLI::IsMember({"front", "side"}));
  cmd->add_option("--yaw", options->yaw_offset, "degrees added to the view's yaw");
  cmd->add_option("--pitch", options->pitch, "degrees, positive looks down from above")->check(CLI::Range(-89.0, 89.0));
  cmd->add_option("--width", options->width, "panel width in pixels")->check(CLI::Range(1, kMaxRenderSide));
  cmd->add_option("--height", options->height, "panel height in pixels")->check(CLI::Range(1, kMaxRenderSide));
  cmd->add_option("--max-error", options->max_error, "top of the colour scale (default: 99th percentile)");
  cmd->callback([options, &exit_code] { exit_code = RunRender(*options); });
}

}  // namespace meshae::lab
