// meshae-lab codec-eval --dataset DIR --split NAME --k1 48 --k2 45 [--detail none|template] [--maps gt|axiomatic]
// [--basis BASIS_DIR] [--json]: the linear spectral codec's reconstruction error on a split's test shapes.
//
// The basis is built from the split's train shapes (as `fmn` would) unless --basis names a saved one. Each test
// shape s is read, area-normalised and given operators; its basis is Ytilde_s = C_ts Ytilde_t with C_ts from
// its map to its category's template (ground truth, or axiomatic matching with --maps axiomatic); it is encoded,
// decoded onto the template and put back into s's frame. The truth is s's own vertices at the template's
// ground-truth correspondence, X_s[T_ts]. Metric (docs/design.md section 2): both mapped into [-1,1] with the
// category's bounding box over the dataset (one scale for all axes by default, --box per-axis otherwise), squared error summed over the template's vertices
// (`mse_sum_per_shape`, the paper's Table 1 figure) and per vertex (`mse_per_vertex`), averaged over test shapes.
// Both decoder variants are computed (they share everything up to the decode); --detail picks the one reported
// at the top level.
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/common/status_macros.h"
#include "core/common/timer.h"
#include "core/data/dataset.h"
#include "core/model/autoencoder_examples.h"
#include "core/model/basis_builder.h"
#include "core/model/linear_codec_model.h"
#include "core/model/saved_basis.h"
#include "core/spectral/operator_cache.h"
#include "tools/lab/basis_settings.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"

namespace meshae::lab {
namespace {

struct CodecEvalOptions {
  std::string dataset_path;
  std::string basis_dir;  // empty: build from the split's train shapes
  std::string detail = "none";
  std::string box = "uniform";
  bool json = false;
  BasisFlags basis;
};

constexpr CodecDetail kDetails[] = {CodecDetail::kNone, CodecDetail::kTemplate};
const char* DetailName(CodecDetail d) { return d == CodecDetail::kNone ? "none" : "template"; }

struct ShapeResult {
  std::string name, category;
  ReconstructionError error[2];  // by kDetails
  // The best the decoder (detail none) can do: the truth's own code, z* = pinv(Ytilde_t) Phi_t^+ X_truth. The gap
  // between error[0] and this is what the encoder side (the map to the template, the shape's basis) costs.
  ReconstructionError oracle;
  double seconds = 0;
};

// The errors of one test shape under both decoder variants.
absl::StatusOr<ShapeResult> EvaluateShape(const Dataset& dataset, int shape, const LinearCodecModel* models[2],
                                          const BasisBuildOptions& build, BoxScaling scaling,
                                          OperatorCache& cache) {
  Stopwatch watch;
  PrepareShapeOptions scoring;
  scoring.ground_truth_target = true;
  scoring.operators = NetworkShapeOperatorOptions(build);  // the linear encoder needs no gradients, k1 eigenpairs
  MESHAE_ASSIGN_OR_RETURN(const PreparedShape prepared,
                          PrepareShape(dataset, shape, models[0]->basis(), build, cache, scoring));
  const AutoencoderExample& e = prepared.example;
  const BasisTemplate& tmpl = models[0]->basis().templates[e.template_index];
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd z, models[0]->Encode(*e.ops, e.Ytilde, e.xyz));

  ShapeResult result{e.name, e.category};
  {
    // e.target is the truth in the normalised frame the template's code lives in.
    MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd z_best, models[0]->Encode(tmpl.operators, tmpl.Ytilde, e.target));
    MESHAE_ASSIGN_OR_RETURN(const VertexMatrix best, models[0]->Decode(e.template_index, z_best));
    MESHAE_ASSIGN_OR_RETURN(result.oracle, BoxNormalizedSquaredError(prepared.normalization.Undo(best),
                                                                     prepared.file_target, tmpl.metric_box, scaling));
  }
  for (int d = 0; d < 2; ++d) {
    MESHAE_ASSIGN_OR_RETURN(const VertexMatrix decoded, models[d]->Decode(e.template_index, z));
    MESHAE_ASSIGN_OR_RETURN(result.error[d], BoxNormalizedSquaredError(prepared.normalization.Undo(decoded),
                                                                       prepared.file_target, tmpl.metric_box, scaling));
  }
  result.seconds = watch.Seconds();
  return result;
}

struct Aggregate {
  int shapes = 0;
  double sum[2] = {0, 0}, per_vertex[2] = {0, 0}, oracle_sum = 0;
  void Add(const ShapeResult& r) {
    ++shapes;
    oracle_sum += r.oracle.sum;
    for (int d = 0; d < 2; ++d) {
      sum[d] += r.error[d].sum;
      per_vertex[d] += r.error[d].per_vertex;
    }
  }
  nlohmann::json Json(int d) const {
    return {{"shapes", shapes},
            {"mse_sum_per_shape", sum[d] / shapes},
            {"mse_per_vertex", per_vertex[d] / shapes},
            {"decoder_floor_mse_sum_per_shape", oracle_sum / shapes}};
  }
};

int RunCodecEval(CodecEvalOptions options) {
  Stopwatch total;
  if (absl::Status s = ApplyBasisFlags(options.basis); !s.ok()) return Fail(s);
  const int reported = options.detail == "template" ? 1 : 0;
  const BoxScaling scaling = options.box == "per-axis" ? BoxScaling::kPerAxis : BoxScaling::kUniform;
  absl::StatusOr<Dataset> dataset = LoadDataset(options.dataset_path);
  if (!dataset.ok()) return Fail(dataset.status(), options.dataset_path);
  const std::string split_name = options.basis.split.empty() ? dataset->splits.front().name : options.basis.split;
  absl::StatusOr<const DatasetSplit*> split = dataset->Split(split_name);
  if (!split.ok()) return Fail(split.status(), options.dataset_path);
  if ((*split)->test.empty()) {
    return Fail(absl::InvalidArgumentError(absl::StrCat("split '", split_name, "' has no test shapes")));
  }
  if (dataset->ground_truth == GroundTruthKind::kNone) {
    return Fail(absl::FailedPreconditionError("scoring needs ground-truth correspondence, and this dataset has none"),
                options.dataset_path);
  }

  OperatorCache cache;
  BasisBuildOptions& build = options.basis.build;
  build.cache = &cache;
  std::shared_ptr<SavedBasis> basis;
  nlohmann::json basis_json;
  if (options.basis_dir.empty()) {
    absl::StatusOr<BuiltBasis> built = BuildLatentBasis(*dataset, (*split)->train, build, StderrProgress());
    if (!built.ok()) return Fail(built.status(), options.dataset_path);
    built->basis.config.split = split_name;
    basis_json = BasisReportJson(built->report, built->basis);
    basis = std::make_shared<SavedBasis>(std::move(built->basis));
  } else {
    absl::StatusOr<SavedBasis> read = ReadSavedBasis(options.basis_dir);
    if (!read.ok()) return Fail(read.status(), options.basis_dir);
    // The saved basis decides k1 and k2, and test shapes are mapped the way its network was unless --maps says
    // otherwise.
    build.k1 = read->config.k1;
    build.k2 = read->config.k2;
    if (options.basis.maps.empty()) {
      absl::StatusOr<PointMapSource> maps = ParsePointMapSource(read->config.maps);
      if (!maps.ok()) return Fail(maps.status(), options.basis_dir);
      build.maps = *maps;
    }
    basis_json = {{"dir", options.basis_dir}, {"k1", build.k1}, {"k2", build.k2}, {"maps", read->config.maps},
                  {"split", read->config.split}, {"shapes", read->config.num_shapes}};
    basis = std::make_shared<SavedBasis>(*std::move(read));
  }
  const double basis_seconds = total.Seconds();

  absl::StatusOr<LinearCodecModel> plain = LinearCodecModel::Create(basis, CodecDetail::kNone);
  if (!plain.ok()) return Fail(plain.status());
  absl::StatusOr<LinearCodecModel> detailed = LinearCodecModel::Create(basis, CodecDetail::kTemplate);
  if (!detailed.ok()) return Fail(detailed.status());
  const LinearCodecModel* models[2] = {&*plain, &*detailed};

  std::vector<ShapeResult> results;
  Aggregate overall;
  std::map<std::string, Aggregate> by_category;
  const std::vector<int>& test = (*split)->test;
  for (size_t i = 0; i < test.size(); ++i) {
    absl::StatusOr<ShapeResult> r = EvaluateShape(*dataset, test[i], models, build, scaling, cache);
    if (!r.ok()) return Fail(r.status(), dataset->shapes[test[i]].name);
    std::fprintf(stderr, "[test %zu/%zu] %s: mse_sum %.3f (detail none) %.3f (template)\n", i + 1, test.size(),
                 r->name.c_str(), r->error[0].sum, r->error[1].sum);
    overall.Add(*r);
    by_category[r->category].Add(*r);
    results.push_back(*std::move(r));
  }
  const double eval_seconds = total.Seconds() - basis_seconds;

  if (options.json) {
    nlohmann::json out = overall.Json(reported);
    out["dataset"] = options.dataset_path;
    out["split"] = split_name;
    out["k1"] = basis->config.k1;
    out["k2"] = basis->config.k2;
    out["detail"] = DetailName(kDetails[reported]);
    out["maps"] = PointMapSourceName(build.maps);
    out["metric"] = "squared error on [-1,1]-normalised meshes (per-category dataset box), summed over template "
                    "vertices (mse_sum_per_shape) or averaged (mse_per_vertex), mean over test shapes";
    out["box_scaling"] = BoxScalingName(scaling);
    nlohmann::json categories = nlohmann::json::object();
    for (const auto& [name, agg] : by_category) categories[name] = agg.Json(reported);
    out["categories"] = categories;
    nlohmann::json by_detail = nlohmann::json::object();
    for (int d = 0; d < 2; ++d) {
      nlohmann::json entry = overall.Json(d);
      nlohmann::json cats = nlohmann::json::object();
      for (const auto& [name, agg] : by_category) cats[name] = agg.Json(d);
      entry["categories"] = cats;
      by_detail[DetailName(kDetails[d])] = entry;
    }
    out["by_detail"] = by_detail;
    nlohmann::json list = nlohmann::json::array();
    for (const ShapeResult& r : results) {
      list.push_back({{"shape", r.name},
                      {"category", r.category},
                      {"mse_sum", r.error[reported].sum},
                      {"mse_per_vertex", r.error[reported].per_vertex},
                      {"decoder_floor_mse_sum", r.oracle.sum},
                      {"vertices", r.error[reported].vertices}});
    }
    out["results"] = list;
    out["basis"] = basis_json;
    out["seconds"] = {{"basis", basis_seconds}, {"evaluation", eval_seconds}, {"total", total.Seconds()}};
    std::cout << out.dump(2) << "\n";
    return kExitOk;
  }
  std::printf("%-14s %7s %16s %16s %16s %16s\n", "category", "shapes", "sum (none)", "per vertex", "sum (template)",
              "per vertex");
  auto row = [](const std::string& name, const Aggregate& a) {
    std::printf("%-14s %7d %16.4f %16.3e %16.4f %16.3e\n", name.c_str(), a.shapes, a.sum[0] / a.shapes,
                a.per_vertex[0] / a.shapes, a.sum[1] / a.shapes, a.per_vertex[1] / a.shapes);
  };
  for (const auto& [name, agg] : by_category) row(name, agg);
  if (by_category.size() > 1) row("all", overall);
  std::printf("\n%s box; %s split, k1 %d, k2 %d, %s maps; basis %.1f s, evaluation %.1f s\n", BoxScalingName(scaling), split_name.c_str(),
              basis->config.k1, basis->config.k2, PointMapSourceName(build.maps), basis_seconds, eval_seconds);
  return kExitOk;
}

}  // namespace

void RegisterCodecEvalCommand(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<CodecEvalOptions>();
  CLI::App* cmd = app.add_subcommand("codec-eval", "the linear spectral codec's reconstruction error on test shapes");
  cmd->add_option("--dataset", options->dataset_path, "dataset directory (core/data/dataset.h layouts)")
      ->required();
  cmd->add_option("--detail", options->detail, "decoder variant reported: none or template (both are computed)")
      ->check(CLI::IsMember({"none", "template"}));
  cmd->add_option("--box", options->box,
                  "how the metric box maps onto [-1,1]: uniform (one scale, proportions kept) or per-axis")
      ->check(CLI::IsMember({"uniform", "per-axis"}));
  cmd->add_option("--basis", options->basis_dir, "use this saved basis (meshae-lab fmn) instead of building one");
  cmd->add_flag("--json", options->json, "print a JSON report");
  AddBasisFlags(cmd, options->basis);
  cmd->callback([options, &exit_code] { exit_code = RunCodecEval(*options); });
}

}  // namespace meshae::lab
