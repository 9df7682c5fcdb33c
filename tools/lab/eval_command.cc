// meshae-lab eval --model MODEL_DIR --dataset DIR --split NAME [--shapes test|train] [--maps model|gt|axiomatic|learned]
// [--dump DIR] [--json]: the paper's reconstruction metric (docs/design.md section 2) of a trained model (any kind) on a
// split's test shapes, side by side with the linear codec built on the model's own basis (the same k1, k2 and
// templates). `--shapes train` scores the split's training shapes instead, in the same metric: the difference
// to the test figure is the generalisation gap, the training figure itself what the fit leaves.
//
// Each test shape is prepared exactly as for training (core/model/autoencoder_examples.h: area normalisation,
// operators, its map to the category's template, Ytilde_s = C_ts Ytilde_t), encoded, decoded onto the template
// and put back into the shape's frame. The truth is the shape's own vertices at the template's correspondence,
// X_s[T_ts]. Both are mapped into [-1,1] with the category's box over the dataset (uniform scale); reported:
// the squared error summed over the template's vertices (`mse_sum_per_shape`, Table 1's figure) and per vertex
// (`mse_per_vertex`), per shape, per category, and averaged. The same error is also reported in the
// area-normalised frame (`area_normalized`): reconstruction and truth both in the input's area-normalised frame
// (centred, unit area), mapped into [-1,1] with the category's box over the area-normalised shapes of the
// dataset: the other reading of the paper's "[-1,1]-normalised" (docs/results.md gives both).
//
// The test shape's map to its template (the encoder's input) follows --maps: by default the model's own (gt, or
// for a model trained on learned maps the matcher it carries, or axiomatic); the truth is always the dataset's. --dump writes, per shape, the input, the
// reconstruction and the truth (both on the template's connectivity) for `meshae-lab render`.
#include <filesystem>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"

#include "core/common/status_macros.h"
#include "core/common/timer.h"
#include "core/data/dataset.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/normalization.h"
#include "core/model/autoencoder_examples.h"
#include "core/model/linear_codec_model.h"
#include "core/nn/torch_runtime.h"
#include "core/service/codec_loader.h"
#include "core/service/matcher_kind.h"
#include "core/store/model_store.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"
#include "tools/lab/match_settings.h"
#include "tools/lab/model_settings.h"

namespace meshae::lab {
namespace {

struct EvalOptions {
  std::string model_dir, dataset_path, split, maps = "model", dump_dir, operator_cache_dir;
  int torch_threads = 1;  // measured: 2 threads oversubscribe 2 cores (docs/benchmarks.md)
  std::string matmul_precision = "model";  // model (its training precision, as the server serves it) | float32 | bfloat16
  std::string shapes = "test";  // which of the split's shapes: test | train
  int limit = 0;  // evaluate the first N shapes only (0: all)
  bool json = false;
  AxiomaticMatchOptions match = RecommendedAxiomaticMatchOptions();
};

struct Mean {
  int shapes = 0;
  double sum = 0, per_vertex = 0;
  double area_sum = 0, area_per_vertex = 0;  // the area-normalised frame
  void Add(const ReconstructionError& e, const ReconstructionError& area) {
    ++shapes;
    sum += e.sum;
    per_vertex += e.per_vertex;
    area_sum += area.sum;
    area_per_vertex += area.per_vertex;
  }
  double Average(double total) const { return shapes ? total / shapes : 0.0; }
  nlohmann::json Json() const {
    return {{"shapes", shapes},
            {"mse_sum_per_shape", Average(sum)},
            {"mse_per_vertex", Average(per_vertex)},
            {"area_normalized", {{"mse_sum_per_shape", Average(area_sum)}, {"mse_per_vertex", Average(area_per_vertex)}}}};
  }
};

// Per category, the box over its shapes in the dataset after each is area-normalised (centred, unit area).
absl::StatusOr<std::map<std::string, BoundingBox>> AreaNormalizedBoxes(const Dataset& dataset,
                                                                       const SavedBasis& basis) {
  std::map<std::string, BoundingBox> boxes;
  for (const BasisTemplate& t : basis.templates) {
    MESHAE_ASSIGN_OR_RETURN(const DatasetCategory* category, dataset.Category(t.category));
    BoundingBox& box = boxes[t.category];
    for (const int s : category->shapes) {
      absl::StatusOr<TriMesh> mesh = LoadShapeMesh(dataset, s);
      if (!mesh.ok()) return Annotate(mesh.status(), dataset.shapes[s].name);
      MESHAE_RETURN_IF_ERROR(Annotate(NormalizeArea(*mesh).status(), dataset.shapes[s].name));
      box.Extend(mesh->V);
    }
  }
  return boxes;
}

// --maps: "model" is the map source the model was trained on; learned maps need the matcher it carries.
absl::Status ResolveEvalMaps(const std::string& maps, const StoredModel& stored, BasisBuildOptions& build) {
  MESHAE_ASSIGN_OR_RETURN(build.maps, ParsePointMapSource(maps == "model" ? stored.basis->config.maps : maps));
  if (build.maps != PointMapSource::kLearned) return absl::OkStatus();
  MESHAE_ASSIGN_OR_RETURN(build.matcher, LoadEmbeddedMatcher(stored));
  if (build.matcher == nullptr) {
    return absl::FailedPreconditionError(
        "--maps learned: the model carries no matcher (it was not trained on learned maps)");
  }
  return absl::OkStatus();
}

absl::Status WriteDump(const std::string& dir, const std::string& name, const TriMesh& input,
                       const TriMesh& template_mesh, const VertexMatrix& reconstruction, const VertexMatrix& truth) {
  MESHAE_RETURN_IF_ERROR(WriteMesh(dir + "/" + name + ".input.obj", input));
  TriMesh rec = template_mesh;
  rec.V = reconstruction;
  MESHAE_RETURN_IF_ERROR(WriteMesh(dir + "/" + name + ".reconstruction.obj", rec));
  TriMesh gt = template_mesh;
  gt.V = truth;
  return WriteMesh(dir + "/" + name + ".truth.obj", gt);
}

int RunEval(const EvalOptions& o) {
  Stopwatch total;
  nn::ConfigureTorchThreads(o.torch_threads);
  absl::StatusOr<CodecLoadOptions> load = ParseCodecLoadPrecision(o.matmul_precision);  // "model": as served
  if (!load.ok()) return Fail(load.status(), "--matmul-precision");
  if (load->matmul_precision) nn::SetDefaultMatmulPrecision(*load->matmul_precision);  // warns if emulated
  absl::StatusOr<std::shared_ptr<const StoredModel>> stored = LoadModelDirectory(o.model_dir);
  if (!stored.ok()) return Fail(stored.status(), o.model_dir);
  absl::StatusOr<std::shared_ptr<const LatentCodec>> codec = LoadLatentCodec(**stored, *load);
  if (!codec.ok()) return Fail(codec.status(), o.model_dir);
  const std::string scored_precision = (*codec)->arithmetic();  // the autoencoder's products, or "double"
  absl::StatusOr<LinearCodecModel> linear = LinearCodecModel::Create((*stored)->basis, CodecDetail::kNone);
  if (!linear.ok()) return Fail(linear.status(), o.model_dir);
  const SavedBasis& basis = *(*stored)->basis;

  absl::StatusOr<Dataset> dataset = LoadDataset(o.dataset_path);
  if (!dataset.ok()) return Fail(dataset.status(), o.dataset_path);
  const std::string split_name = o.split.empty() ? basis.config.split : o.split;
  absl::StatusOr<const DatasetSplit*> split = dataset->Split(split_name);
  if (!split.ok()) return Fail(split.status(), o.dataset_path);

  BasisBuildOptions build;
  build.k1 = basis.config.k1;
  build.k2 = basis.config.k2;
  build.match = o.match;
  build.template_k_eig = std::max(build.template_k_eig, (*codec)->encoder_k_eig());
  if (absl::Status s = ResolveEvalMaps(o.maps, **stored, build); !s.ok()) return Fail(s, o.model_dir);
  if (!o.dump_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(o.dump_dir, ec);
    if (ec) return Fail(absl::InternalError(ec.message()), o.dump_dir);
  }

  absl::StatusOr<std::map<std::string, BoundingBox>> area_boxes = AreaNormalizedBoxes(*dataset, basis);
  if (!area_boxes.ok()) return Fail(area_boxes.status(), o.dataset_path);
  OperatorCacheOptions cache_options;
  cache_options.disk_directory = o.operator_cache_dir;  // empty: memory only
  OperatorCache cache(cache_options);
  PrepareShapeOptions scoring;
  scoring.ground_truth_target = true;  // the metric's truth, also with --maps axiomatic
  std::map<std::string, Mean> model_by_category, linear_by_category;
  Mean model_all, linear_all;
  nlohmann::json shapes = nlohmann::json::array();
  double encode_seconds = 0, decode_seconds = 0;
  int done = 0;
  const std::vector<int>& scored = o.shapes == "train" ? (*split)->train : (*split)->test;
  for (const int shape : scored) {
    if (o.limit > 0 && done >= o.limit) break;
    absl::StatusOr<PreparedShape> prepared = PrepareShape(*dataset, shape, basis, build, cache, scoring);
    if (!prepared.ok()) return Fail(prepared.status(), o.dataset_path);
    const AutoencoderExample& e = prepared->example;
    const BasisTemplate& tmpl = basis.templates[e.template_index];
    const VertexMatrix area_target = prepared->normalization.Apply(prepared->file_target);
    const BoundingBox& area_box = area_boxes->at(e.category);
    struct Scored {
      ReconstructionError file, area;
    };
    auto score = [&](const LatentCodec& c, double* enc_s, double* dec_s, VertexMatrix* out) -> absl::StatusOr<Scored> {
      Stopwatch w;
      MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd z, c.Encode(*e.ops, e.Ytilde, e.xyz));
      if (enc_s) *enc_s += w.Lap();
      MESHAE_ASSIGN_OR_RETURN(const VertexMatrix decoded, c.Decode(e.template_index, z));
      if (dec_s) *dec_s += w.Lap();
      *out = prepared->normalization.Undo(decoded);
      Scored scored;
      MESHAE_ASSIGN_OR_RETURN(scored.file, BoxNormalizedSquaredError(*out, prepared->file_target, tmpl.metric_box));
      MESHAE_ASSIGN_OR_RETURN(scored.area, BoxNormalizedSquaredError(decoded, area_target, area_box));
      return scored;
    };
    VertexMatrix model_rec, linear_rec;
    absl::StatusOr<Scored> model_error = score(**codec, &encode_seconds, &decode_seconds, &model_rec);
    if (!model_error.ok()) return Fail(model_error.status(), e.name);
    absl::StatusOr<Scored> linear_error = score(*linear, nullptr, nullptr, &linear_rec);
    if (!linear_error.ok()) return Fail(linear_error.status(), e.name);
    model_all.Add(model_error->file, model_error->area);
    linear_all.Add(linear_error->file, linear_error->area);
    model_by_category[e.category].Add(model_error->file, model_error->area);
    linear_by_category[e.category].Add(linear_error->file, linear_error->area);
    shapes.push_back({{"name", e.name},
                      {"category", e.category},
                      {"mse_sum", model_error->file.sum},
                      {"mse_per_vertex", model_error->file.per_vertex},
                      {"area_mse_sum", model_error->area.sum},
                      {"linear_mse_sum", linear_error->file.sum},
                      {"linear_area_mse_sum", linear_error->area.sum}});
    if (!o.dump_dir.empty()) {
      if (absl::Status s = WriteDump(o.dump_dir, e.name, prepared->file_mesh, tmpl.mesh, model_rec,
                                     prepared->file_target);
          !s.ok()) {
        return Fail(s, o.dump_dir);
      }
    }
    ++done;
    std::fprintf(stderr, "[eval %d/%zu] %s %.4f, area-normalised %.4f (linear %.4f, %.4f)\n", done, scored.size(),
                 e.name.c_str(), model_error->file.sum, model_error->area.sum, linear_error->file.sum,
                 linear_error->area.sum);
  }
  if (done == 0) return Fail(absl::InvalidArgumentError(absl::StrCat("the split has no ", o.shapes, " shapes")), split_name);

  nlohmann::json by_category = nlohmann::json::object();
  for (const auto& [category, mean] : model_by_category) {
    by_category[category] = {{"model", mean.Json()}, {"linear", linear_by_category[category].Json()}};
  }
  nlohmann::json out = {{"model", o.model_dir},
                        {"kind", (*stored)->manifest.kind},
                        {"config", nlohmann::json::parse((*stored)->manifest.config_json)},
                        {"dataset", o.dataset_path},
                        {"split", split_name},
                        {"scored", o.shapes},
                        {"maps", PointMapSourceName(build.maps)},
                        {"matmul_precision", scored_precision},
                        {"metric", "squared error on [-1,1] category-box-normalised meshes (uniform scale)"},
                        {"mse_sum_per_shape", model_all.Json()["mse_sum_per_shape"]},
                        {"mse_per_vertex", model_all.Json()["mse_per_vertex"]},
                        {"area_normalized", model_all.Json()["area_normalized"]},
                        {"area_metric",
                         "the same on area-normalised meshes (centred, unit area), the box over the category's "
                         "area-normalised shapes"},
                        {"shapes", done},
                        {"linear", linear_all.Json()},
                        {"by_category", by_category},
                        {"per_shape", shapes},
                        {"seconds",
                         {{"encode_per_shape", encode_seconds / done},
                          {"decode_per_shape", decode_seconds / done},
                          {"total", total.Seconds()}}}};
  if (o.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    std::printf("%s (%s) on %s/%s, %d %s shapes, maps %s: mse_sum_per_shape %.4f, per vertex %.3g; linear codec "
                "%.4f; area-normalised frame %.4f (linear %.4f)\n",
                o.model_dir.c_str(), (*stored)->manifest.kind.c_str(), o.dataset_path.c_str(), split_name.c_str(),
                done, o.shapes.c_str(), PointMapSourceName(build.maps), model_all.sum / done,
                model_all.per_vertex / done, linear_all.sum / done, model_all.area_sum / done,
                linear_all.area_sum / done);
    for (const auto& [category, mean] : model_by_category) {
      const Mean& lin = linear_by_category[category];
      std::printf("  %-12s %.4f (linear %.4f); area-normalised %.4f (linear %.4f)\n", category.c_str(),
                  mean.sum / mean.shapes, lin.sum / mean.shapes, mean.area_sum / mean.shapes,
                  lin.area_sum / mean.shapes);
    }
  }
  return kExitOk;
}

}  // namespace

void RegisterEvalCommand(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<EvalOptions>();
  CLI::App* cmd = app.add_subcommand("eval", "reconstruction error of a trained model on a split's test shapes");
  cmd->add_option("--model", o->model_dir, "model directory (meshae-lab train --out, or a store version)")->required();
  cmd->add_option("--dataset", o->dataset_path, "dataset directory")->required();
  cmd->add_option("--split", o->split, "split whose test shapes are scored (default: the model's training split)");
  cmd->add_option("--shapes", o->shapes, "score the split's test shapes (default) or its training shapes")
      ->check(CLI::IsMember({"test", "train"}));
  cmd->add_option("--maps", o->maps,
                  "test shapes' maps to the template: model (default: the maps the model was trained on, learned ones "
                  "through the matcher it carries), gt, axiomatic or learned")
      ->check(CLI::IsMember({"model", "gt", "axiomatic", "learned"}));
  cmd->add_option("--operator-cache", o->operator_cache_dir,
                  "operator cache directory (the disk tier: each test shape is eigensolved once, ever)");
  cmd->add_option("--dump", o->dump_dir, "write input, reconstruction and truth meshes per shape here");
  cmd->add_option("--limit", o->limit, "score only the first N shapes")->check(CLI::Range(0, 1000000));
  cmd->add_option("--matmul-precision", o->matmul_precision,
                  "precision of the network's products: model (default: the one it was trained in, as the server "
                  "serves it; float32 where this CPU only emulates bfloat16), float32 or bfloat16")
      ->check(CLI::IsMember({"model", "float32", "bfloat16"}));
  cmd->add_option("--torch-threads", o->torch_threads, "LibTorch intra-op threads (default 1; 0: all cores)")
      ->check(CLI::Range(0, 256));
  cmd->add_flag("--json", o->json, "print a JSON report");
  AddAxiomaticMatchFlags(cmd, o->match);
  cmd->callback([o, &exit_code] { exit_code = RunEval(*o); });
}

}  // namespace meshae::lab
