// meshae-lab match-eval --dataset DIR [--pairs PAIRS.txt] [--limit N] [--geodesic heat|dijkstra] [--json]: the
// geodesic error of `match` over a dataset's test pairs, scored like the Python reference scorer so that the
// numbers compare with docs/benchmarks.md.
//
// Scoring of one pair: GroundTruthPairs gives corresponding vertices (t_k on the target, s_k on the source); the
// map sends t_k to target_to_source[t_k], and the error of point k is the geodesic distance on the SOURCE mesh
// between that vertex and s_k, divided by sqrt(source area), x100. A pair's score is the mean over its points;
// the summary is the mean and the median over pairs of those per-pair means (as the reference reports them).
// Dijkstra is the default geodesic because the reference uses it; heat is closer to true geodesics (shorter).
//
// Timings: `seconds_per_pair` is the matching alone (fmap + ZoomOut), the figure the targets are about;
// spectra are computed once per shape (a shape in several pairs is read and eigensolved once) and reported apart,
// as is the scoring.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/common/timer.h"
#include "core/data/dataset.h"
#include "core/data/dataset_ground_truth.h"
#include "core/fmap/axiomatic_matching.h"
#include "core/mesh/normalization.h"
#include "core/model/learned_matcher.h"
#include "core/service/matcher_kind.h"
#include "core/store/model_store.h"
#include "absl/strings/str_cat.h"
#include "core/spectral/geodesics.h"
#include "core/spectral/mesh_operators.h"
#include "core/spectral/operator_cache.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"
#include "tools/lab/match_settings.h"

namespace meshae::lab {

namespace {

struct MatchEvalOptions {
  std::string dataset_path;
  std::string pairs_path;  // empty: the dataset's own test pairs
  int limit = 0;           // 0: every pair
  std::string geodesic = "dijkstra";
  bool json = false;
  int threads = 1;
  AxiomaticMatchOptions match = RecommendedAxiomaticMatchOptions();
  std::string matcher_dir;  // a matcher model directory: learned maps instead of axiomatic ones
  LearnedMatchOptions learned;
  std::string learned_init = "fmap";
};

struct PairResult {
  std::string source, target;
  int points = 0;
  double mean = 0, median = 0;
  double seconds = 0;  // fmap + zoomout
  double fmap_seconds = 0, zoomout_seconds = 0, spectra_seconds = 0, scoring_seconds = 0;
  double chosen_weight = 0;
  std::vector<double> candidate_scores;
  MatchQuality quality;
  double raw_mean = -1;  // learned maps: the error before ZoomOut
  LearnedMatchQuality learned_quality;
};

// One shape, read and area-normalised once; its operators come from the cache.
struct LoadedShape {
  TriMesh mesh;
  std::shared_ptr<const MeshOperators> ops;
};

class ShapeStore {
 public:
  ShapeStore(const Dataset& dataset, MeshOperatorOptions op_options)
      : dataset_(dataset), op_options_(std::move(op_options)) {}

  // Adds the time spent reading and eigensolving (zero on a repeat) to `seconds`.
  absl::StatusOr<const LoadedShape*> Get(int shape, double* seconds) {
    if (auto it = shapes_.find(shape); it != shapes_.end()) return &it->second;
    Stopwatch watch;
    absl::StatusOr<TriMesh> mesh = LoadShapeMesh(dataset_, shape);
    if (!mesh.ok()) return mesh.status();
    if (absl::StatusOr<SimilarityTransform> t = NormalizeArea(*mesh); !t.ok()) return t.status();
    absl::StatusOr<std::shared_ptr<const MeshOperators>> ops = cache_.GetOrCompute(*mesh, op_options_);
    if (!ops.ok()) return ops.status();
    LoadedShape& loaded = shapes_[shape];
    loaded.mesh = *std::move(mesh);
    loaded.ops = *std::move(ops);
    *seconds += watch.Seconds();
    return &loaded;
  }

 private:
  const Dataset& dataset_;
  const MeshOperatorOptions op_options_;
  // The meshes are kept beside the cache because matching and scoring need them too; the cache bounds the
  // operators' memory (FAUST_r's 100 shapes at k = 128 fit its default 1 GiB).
  OperatorCache cache_;
  std::map<int, LoadedShape> shapes_;
};

double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  if (values.size() % 2 == 1) return values[mid];
  const double upper = values[mid];
  return 0.5 * (upper + *std::max_element(values.begin(), values.begin() + mid));
}

// A learned matcher and the sides of the shapes it has seen.
struct LearnedSides {
  std::shared_ptr<const LearnedMatcher> matcher;
  std::map<int, LearnedMatchSide> sides;
  double seconds = 0;  // preparing sides (the network's forward passes)

  absl::StatusOr<const LearnedMatchSide*> Side(int shape, const TriMesh& mesh, const MeshOperators& ops,
                                               const LearnedMatchOptions& options) {
    if (auto it = sides.find(shape); it != sides.end()) return &it->second;
    Stopwatch watch;
    absl::StatusOr<LearnedMatchSide> side = matcher->PrepareSide(mesh, ops, options);
    if (!side.ok()) return side.status();
    seconds += watch.Seconds();
    return &(sides[shape] = *std::move(side));
  }
};

absl::StatusOr<PairResult> EvaluatePair(const Dataset& dataset, const ShapePair& pair, ShapeStore& store,
                                        const MatchEvalOptions& options, LearnedSides* learned) {
  PairResult result{pair.source, pair.target};
  absl::StatusOr<int> source_index = dataset.ShapeIndex(pair.source);
  if (!source_index.ok()) return source_index.status();
  absl::StatusOr<int> target_index = dataset.ShapeIndex(pair.target);
  if (!target_index.ok()) return target_index.status();
  absl::StatusOr<const LoadedShape*> source = store.Get(*source_index, &result.spectra_seconds);
  if (!source.ok()) return source.status();
  absl::StatusOr<const LoadedShape*> target = store.Get(*target_index, &result.spectra_seconds);
  if (!target.ok()) return target.status();

  Stopwatch watch;
  std::vector<int> target_to_source, raw_target_to_source;
  if (learned != nullptr) {
    // Each shape's side (its features and samples) once, as a server prepares a template's once.
    absl::StatusOr<const LearnedMatchSide*> source_side =
        learned->Side(*source_index, (*source)->mesh, *(*source)->ops, options.learned);
    if (!source_side.ok()) return source_side.status();
    absl::StatusOr<const LearnedMatchSide*> target_side =
        learned->Side(*target_index, (*target)->mesh, *(*target)->ops, options.learned);
    if (!target_side.ok()) return target_side.status();
    absl::StatusOr<LearnedMatch> match = learned->matcher->Match(**source_side, *(*source)->ops, **target_side,
                                                                 *(*target)->ops, options.learned);
    if (!match.ok()) return match.status();
    result.seconds = watch.Lap();
    result.fmap_seconds = match->seconds.raw;
    result.zoomout_seconds = match->seconds.zoomout;
    result.learned_quality = match->quality;
    target_to_source = std::move(match->target_to_source);
    raw_target_to_source = std::move(match->raw_target_to_source);
  } else {
    absl::StatusOr<AxiomaticMatch> match =
        MatchAxiomatic((*source)->mesh, *(*source)->ops, (*target)->mesh, *(*target)->ops, options.match);
    if (!match.ok()) return match.status();
    result.seconds = watch.Lap();
    result.fmap_seconds = match->seconds.fmap;
    result.zoomout_seconds = match->seconds.zoomout;
    result.chosen_weight = match->chosen_orientation_weight;
    result.candidate_scores = match->candidate_scores;
    result.quality = match->quality;
    target_to_source = std::move(match->target_to_source);
  }

  absl::StatusOr<CorrespondingVertices> truth =
      GroundTruthPairs(dataset, *source_index, *target_index, (*source)->mesh, (*target)->mesh);
  if (!truth.ok()) return truth.status();
  GeodesicErrorOptions geodesic;
  geodesic.method = options.geodesic == "heat" ? GeodesicMethod::kHeat : GeodesicMethod::kDijkstra;
  const auto score = [&](const std::vector<int>& map) -> absl::StatusOr<GeodesicError> {
    std::vector<int> predicted;
    predicted.reserve(truth->target_vertices.size());
    for (int t : truth->target_vertices) predicted.push_back(map[t]);
    // ComputeGeodesicError measures on the mesh it is given: the source, where predicted and true vertices lie.
    return ComputeGeodesicError((*source)->mesh, predicted, truth->source_vertices, geodesic);
  };
  absl::StatusOr<GeodesicError> error = score(target_to_source);
  if (!error.ok()) return error.status();
  if (!raw_target_to_source.empty()) {
    absl::StatusOr<GeodesicError> raw = score(raw_target_to_source);
    if (!raw.ok()) return raw.status();
    result.raw_mean = raw->mean;
  }
  result.scoring_seconds = watch.Lap();
  result.points = static_cast<int>(truth->target_vertices.size());
  result.mean = error->mean;
  result.median = error->median;
  return result;
}

int RunMatchEval(const MatchEvalOptions& options) {
  Stopwatch total;
  absl::StatusOr<Dataset> dataset = LoadDataset(options.dataset_path);
  if (!dataset.ok()) return Fail(dataset.status(), options.dataset_path);
  // LoadTestPairs reads the dataset's own pairs file; pointing it at --pairs keeps its parsing and its check that
  // every name is a shape of the dataset (so a typo fails before any work is done).
  if (!options.pairs_path.empty()) dataset->test_pairs_path = options.pairs_path;
  absl::StatusOr<std::vector<ShapePair>> pairs = LoadTestPairs(*dataset);
  if (!pairs.ok()) return Fail(pairs.status(), options.pairs_path.empty() ? options.dataset_path : options.pairs_path);
  if (options.limit > 0 && pairs->size() > static_cast<size_t>(options.limit)) pairs->resize(options.limit);
  if (pairs->empty()) return Fail(absl::InvalidArgumentError("no pairs to evaluate"), options.pairs_path);

  std::unique_ptr<LearnedSides> learned;
  if (!options.matcher_dir.empty()) {
    absl::StatusOr<std::shared_ptr<const StoredModel>> stored = LoadModelDirectory(options.matcher_dir);
    if (!stored.ok()) return Fail(stored.status(), options.matcher_dir);
    absl::StatusOr<std::shared_ptr<const LearnedMatcher>> matcher = LoadMatcherKind(**stored);
    if (!matcher.ok()) return Fail(matcher.status(), options.matcher_dir);
    learned = std::make_unique<LearnedSides>();
    learned->matcher = *std::move(matcher);
  }
  const MeshOperatorOptions op_options = learned ? learned->matcher->OperatorOptions(options.learned, options.threads)
                                                 : MatchingOperatorOptions(options.match, options.threads);
  ShapeStore store(*dataset, op_options);
  std::vector<PairResult> results;
  for (size_t i = 0; i < pairs->size(); ++i) {
    const ShapePair& pair = (*pairs)[i];
    absl::StatusOr<PairResult> r = EvaluatePair(*dataset, pair, store, options, learned.get());
    if (!r.ok()) return Fail(r.status(), pair.source + " -> " + pair.target);
    std::fprintf(stderr, "[%zu/%zu] %s -> %s: mean %.2f median %.2f x100%s (match %.2f s, spectra %.2f s, score %.2f s)\n",
                 i + 1, pairs->size(), pair.source.c_str(), pair.target.c_str(), r->mean, r->median,
                 r->raw_mean >= 0 ? absl::StrCat(", raw ", r->raw_mean).c_str() : "", r->seconds,
                 r->spectra_seconds, r->scoring_seconds);
    results.push_back(*std::move(r));
  }

  std::vector<double> means;
  double match_seconds = 0, fmap_seconds = 0, zoomout_seconds = 0, spectra_seconds = 0, scoring_seconds = 0;
  int above_10 = 0;
  double raw_sum = 0;
  for (const PairResult& r : results) {
    raw_sum += r.raw_mean;
    means.push_back(r.mean);
    match_seconds += r.seconds;
    fmap_seconds += r.fmap_seconds;
    zoomout_seconds += r.zoomout_seconds;
    spectra_seconds += r.spectra_seconds;
    scoring_seconds += r.scoring_seconds;
    if (!(r.mean <= 10)) ++above_10;  // the count of pairs that went wrong (flips); inf counts too
  }
  const double n = static_cast<double>(results.size());
  double mean_sum = 0;
  for (double m : means) mean_sum += m;
  const double mean = mean_sum / n, median = Median(means);
  const double max = *std::max_element(means.begin(), means.end());

  if (options.json) {
    nlohmann::json out;
    out["dataset"] = options.dataset_path;
    out["pairs_file"] = options.pairs_path.empty() ? dataset->test_pairs_path : options.pairs_path;
    out["pairs"] = results.size();
    out["geodesic_method"] = options.geodesic;
    out["mean_geodesic_error_x100"] = mean;
    out["median_geodesic_error_x100"] = median;
    out["aggregate"] = "mean and median over pairs of each pair's mean error";
    out["max_geodesic_error_x100"] = max;
    out["pairs_above_10"] = above_10;
    out["share_above_10"] = above_10 / n;
    out["matcher"] = options.matcher_dir.empty() ? nlohmann::json(nullptr) : nlohmann::json(options.matcher_dir);
    if (learned) {
      out["raw_mean_geodesic_error_x100"] = raw_sum / n;
      out["learned_options"] = {{"init", std::string(LearnedMapInitName(options.learned.init))},
                                {"zoomout_k_start", options.learned.zoomout_k_start},
                                {"zoomout_k_end", options.learned.zoomout_k_end},
                                {"zoomout_step", options.learned.zoomout_step},
                                {"zoomout_samples", options.learned.zoomout_samples}};
      out["seconds_features"] = learned->seconds;
    }
    out["seconds_per_pair"] = match_seconds / n;
    out["seconds"] = {{"spectra", spectra_seconds}, {"fmap", fmap_seconds},   {"zoomout", zoomout_seconds},
                      {"match", match_seconds},     {"scoring", scoring_seconds}, {"total", total.Seconds()}};
    out["options"] = MatchSettingsJson(options.match, op_options);
    nlohmann::json list = nlohmann::json::array();
    for (const PairResult& r : results) {
      list.push_back({{"source", r.source},
                      {"target", r.target},
                      {"points", r.points},
                      {"mean", r.mean},
                      {"median", r.median},
                      {"seconds", r.seconds},
                      {"fmap_seconds", r.fmap_seconds},
                      {"zoomout_seconds", r.zoomout_seconds},
                      {"orientation_weight", r.chosen_weight},
                      {"candidate_scores", r.candidate_scores},
                      {"raw_mean", r.raw_mean},
                      {"learned_quality",
                       {{"feature_residual", r.learned_quality.feature_residual},
                        {"orthogonality_error", r.learned_quality.orthogonality_error}}},
                      {"quality",
                       {{"descriptor_residual", r.quality.descriptor_residual},
                        {"orientation_residual", r.quality.orientation_residual},
                        {"orthogonality_error", r.quality.orthogonality_error}}}});
    }
    out["results"] = list;
    std::cout << out.dump(2) << "\n";
    return kExitOk;
  }
  std::printf("%-20s %-20s %8s %8s %8s\n", "source", "target", "mean", "median", "sec");
  for (const PairResult& r : results) {
    std::printf("%-20s %-20s %8.2f %8.2f %8.3f\n", r.source.c_str(), r.target.c_str(), r.mean, r.median, r.seconds);
  }
  std::printf("\n%zu pairs, %s geodesics: geodesic error x100 over pairs' means: mean %.2f, median %.2f, max %.2f; "
              "%d pairs above 10\n",
              results.size(), options.geodesic.c_str(), mean, median, max, above_10);
  if (learned) std::printf("raw (before ZoomOut) mean %.2f\n", raw_sum / n);
  std::printf("seconds per pair: match %.3f (fmap %.3f, zoomout %.3f); spectra %.2f and scoring %.2f in all\n",
              match_seconds / n, fmap_seconds / n, zoomout_seconds / n, spectra_seconds, scoring_seconds);
  return kExitOk;
}

}  // namespace

void RegisterMatchEvalCommand(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<MatchEvalOptions>();
  CLI::App* cmd = app.add_subcommand("match-eval", "geodesic error of `match` over a dataset's test pairs");
  cmd->add_option("--dataset", options->dataset_path, "dataset directory (core/data/dataset.h layouts)")
      ->required();
  cmd->add_option("--pairs", options->pairs_path,
                  "pairs file, 'source target' shape names per line (default: the dataset's test pairs)");
  cmd->add_option("--limit", options->limit, "evaluate only the first N pairs (0: all)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--geodesic", options->geodesic, "geodesic distance: dijkstra (the reference scorer's) or heat")
      ->check(CLI::IsMember({"heat", "dijkstra"}));
  cmd->add_flag("--json", options->json, "print a JSON report");
  cmd->add_option("--threads", options->threads, "eigensolver threads")->check(CLI::Range(1, 256));
  AddAxiomaticMatchFlags(cmd, options->match);
  cmd->add_option("--matcher", options->matcher_dir,
                  "a matcher model directory (meshae-lab train --model matcher): score its learned maps");
  cmd->add_option("--learned-init", options->learned_init, "learned raw map: fmap (the learned functional map's point map; default) or features (nearest feature)")
      ->check(CLI::IsMember({"features", "fmap"}));
  cmd->add_option("--learned-zoomout-start", options->learned.zoomout_k_start, "learned: ZoomOut's first size (default 30)")
      ->check(CLI::Range(1, 512));
  cmd->add_option("--learned-zoomout-end", options->learned.zoomout_k_end,
                  "learned: ZoomOut's last size (default 120; 0: no refinement)")
      ->check(CLI::Range(0, 512));
  cmd->add_option("--learned-zoomout-step", options->learned.zoomout_step, "learned: ZoomOut's step (default 15)")
      ->check(CLI::Range(1, 512));
  cmd->add_option("--learned-zoomout-samples", options->learned.zoomout_samples,
                  "learned: farthest-point samples per shape for ZoomOut (default 1500; 0: exact)")
      ->check(CLI::Range(0, 1000000));
  cmd->callback([options, &exit_code] {
    options->learned.init = ParseLearnedMapInit(options->learned_init).value();
    exit_code = RunMatchEval(*options);
  });
}

}  // namespace meshae::lab
