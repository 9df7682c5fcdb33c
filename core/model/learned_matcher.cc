#include "core/model/learned_matcher.h"
#include "core/model/learned_matcher_internal.h"

#include <algorithm>
#include <cmath>
#include <thread>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/common/timer.h"
#include "core/fmap/map_conversion.h"
#include "core/fmap/sampling.h"
#include "core/fmap/zoomout.h"
#include "core/nn/functional_map_layer.h"
#include "core/nn/operator_tensors.h"
#include "core/nn/parameter_io.h"

namespace meshae {

std::string_view LearnedMapInitName(LearnedMapInit init) {
  return init == LearnedMapInit::kFeatures ? "features" : "fmap";
}

absl::StatusOr<LearnedMapInit> ParseLearnedMapInit(std::string_view name) {
  if (name == "features") return LearnedMapInit::kFeatures;
  if (name == "fmap") return LearnedMapInit::kFunctionalMap;
  return absl::InvalidArgumentError(
      absl::StrCat("learned map init '", std::string(name.substr(0, 16)), "': expected features or fmap"));
}

absl::Status CheckLearnedMatchOptions(const LearnedMatchOptions& o) {
  if (o.zoomout_k_end < 0 || o.zoomout_k_end > 512) {
    return absl::InvalidArgumentError(absl::StrCat("zoomout_k_end must be in 0..512, got ", o.zoomout_k_end));
  }
  if (o.zoomout_k_end > 0 && (o.zoomout_k_start < 1 || o.zoomout_k_start > o.zoomout_k_end)) {
    return absl::InvalidArgumentError(absl::StrCat("zoomout_k_start must be in 1..zoomout_k_end, got ",
                                                   o.zoomout_k_start));
  }
  if (o.zoomout_step < 1) return absl::InvalidArgumentError(absl::StrCat("zoomout_step must be >= 1, got ", o.zoomout_step));
  if (o.zoomout_samples < 0) {
    return absl::InvalidArgumentError(absl::StrCat("zoomout_samples must be >= 0, got ", o.zoomout_samples));
  }
  if (o.zoomout_samples > 0 && o.zoomout_k_end > 0 && o.zoomout_samples < o.zoomout_k_end) {
    return absl::InvalidArgumentError(absl::StrCat("zoomout_samples ", o.zoomout_samples,
                                                   " is below zoomout_k_end ", o.zoomout_k_end,
                                                   " (the fit at k_end needs that many)"));
  }
  return absl::OkStatus();
}

LearnedMatcher::LearnedMatcher(const MatcherConfig& config) : config_(config), impl_(std::make_shared<Impl>()) {
  impl_->network = MatcherNetwork(config);
  impl_->network->eval();
}

absl::StatusOr<std::shared_ptr<LearnedMatcher>> LearnedMatcher::Create(const MatcherConfig& config) {
  MESHAE_RETURN_IF_ERROR(CheckMatcherConfig(config));
  return std::shared_ptr<LearnedMatcher>(new LearnedMatcher(config));
}

std::string LearnedMatcher::ConfigJson() const {
  const MatcherConfig& c = config_;
  nlohmann::json j = {{"input", MatcherInputName(c.input)},    {"k", c.k},           {"k_eig", c.k_eig},
                      {"wks_energies", c.wks_energies},          {"width", c.width},
                      {"blocks", c.blocks}, {"features", c.features}, {"dropout", c.dropout},
                      {"dropout_probability", c.dropout_probability}, {"mu", c.mu}};
  return j.dump();
}

namespace {

absl::StatusOr<MatcherConfig> ParseMatcherConfig(std::string_view text) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return absl::InvalidArgumentError("matcher config is not a JSON object");
  MatcherConfig c;
  if (j.contains("input") && !j.at("input").is_string()) return absl::InvalidArgumentError("matcher config input: need a string");
  const std::string input = j.value("input", std::string("wks"));
  if (input == "xyz") {
    c.input = MatcherInput::kXyz;
  } else if (input != "wks") {
    return absl::InvalidArgumentError("matcher config input: expected \"wks\" or \"xyz\"");
  }
  const auto read_int = [&](const char* key, int& out) -> absl::Status {
    if (!j.contains(key)) return absl::OkStatus();
    const nlohmann::json& v = j.at(key);
    if (!v.is_number_integer() || v.get<int64_t>() < 1 || v.get<int64_t>() > 1 << 20) {
      return absl::InvalidArgumentError(absl::StrCat("matcher config ", key, ": need an integer in 1..2^20"));
    }
    out = v.get<int>();
    return absl::OkStatus();
  };
  const auto read_double = [&](const char* key, double& out) -> absl::Status {
    if (!j.contains(key)) return absl::OkStatus();
    if (!j.at(key).is_number()) return absl::InvalidArgumentError(absl::StrCat("matcher config ", key, ": need a number"));
    out = j.at(key).get<double>();
    return absl::OkStatus();
  };
  MESHAE_RETURN_IF_ERROR(read_int("k", c.k));
  MESHAE_RETURN_IF_ERROR(read_int("k_eig", c.k_eig));
  MESHAE_RETURN_IF_ERROR(read_int("wks_energies", c.wks_energies));
  MESHAE_RETURN_IF_ERROR(read_int("width", c.width));
  MESHAE_RETURN_IF_ERROR(read_int("blocks", c.blocks));
  MESHAE_RETURN_IF_ERROR(read_int("features", c.features));
  MESHAE_RETURN_IF_ERROR(read_double("dropout_probability", c.dropout_probability));
  MESHAE_RETURN_IF_ERROR(read_double("mu", c.mu));
  if (j.contains("dropout")) {
    if (!j.at("dropout").is_boolean()) return absl::InvalidArgumentError("matcher config dropout: need a boolean");
    c.dropout = j.at("dropout").get<bool>();
  }
  MESHAE_RETURN_IF_ERROR(CheckMatcherConfig(c));
  return c;
}

}  // namespace

absl::StatusOr<std::shared_ptr<LearnedMatcher>> LearnedMatcher::Load(std::string_view config_json,
                                                                     std::string_view weights) {
  MESHAE_ASSIGN_OR_RETURN(const MatcherConfig config, ParseMatcherConfig(config_json));
  std::shared_ptr<LearnedMatcher> matcher(new LearnedMatcher(config));
  MESHAE_RETURN_IF_ERROR(nn::LoadParameters(*matcher->impl_->network, weights));
  matcher->impl_->network->eval();
  return matcher;
}

std::string LearnedMatcher::SerializeWeights() const { return nn::SerializeParameters(*impl_->network); }

MeshOperatorOptions LearnedMatcher::OperatorOptions(const LearnedMatchOptions& options, int threads) const {
  MeshOperatorOptions o;
  o.k_eig = std::max({config_.k_eig, config_.k, options.zoomout_k_end, 128});
  o.compute_gradients = true;
  o.eigensolver.threads = threads;
  return o;
}

absl::StatusOr<LearnedMatchSide> LearnedMatcher::PrepareSide(const TriMesh& mesh, const MeshOperators& ops,
                                                             const LearnedMatchOptions& options) const {
  // Nothing may escape: this runs on threads of its own (Match) and inside a server's jobs.
  try {
    return PrepareSideUnguarded(mesh, ops, options);
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("learned matcher features: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("learned matcher features: ", e.what()));
  }
}

absl::StatusOr<LearnedMatchSide> LearnedMatcher::PrepareSideUnguarded(const TriMesh& mesh, const MeshOperators& ops,
                                                                      const LearnedMatchOptions& options) const {
  MESHAE_RETURN_IF_ERROR(CheckLearnedMatchOptions(options));
  if (mesh.num_vertices() != ops.num_vertices()) {
    return absl::InvalidArgumentError(absl::StrCat("learned matcher: the mesh has ", mesh.num_vertices(),
                                                   " vertices, its operators ", ops.num_vertices()));
  }
  if (ops.k() < options.zoomout_k_end) {
    return absl::InvalidArgumentError(absl::StrCat("learned matcher: the operators have ", ops.k(),
                                                   " eigenpairs, ZoomOut to ", options.zoomout_k_end, " needs more"));
  }
  MESHAE_ASSIGN_OR_RETURN(const MatcherShape shape, PrepareMatcherShape(mesh, ops, config_));
  LearnedMatchSide side;
  side.num_vertices = mesh.num_vertices();
  side.zoomout_samples = options.zoomout_samples;
  try {
    torch::NoGradGuard no_grad;
    const torch::Tensor features = impl_->network->forward(shape);
    side.coefficients = nn::ToEigen(torch::matmul(shape.projection, features));
    const torch::Tensor normalised =
        torch::nn::functional::normalize(features, torch::nn::functional::NormalizeFuncOptions().dim(1)).contiguous();
    side.features = Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        normalised.data_ptr<float>(), normalised.size(0), normalised.size(1));
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("learned matcher features: ", e.what_without_backtrace()));
  }
  if (!side.features.allFinite()) return absl::InternalError("learned matcher: non-finite features");
  if (options.zoomout_k_end > 0 && options.zoomout_samples > 0) {
    const int count = static_cast<int>(std::min<int64_t>(options.zoomout_samples, mesh.num_vertices()));
    MESHAE_ASSIGN_OR_RETURN(WeightedSamples samples, FarthestPointSamplingWithWeights(mesh.V, ops.mass, count));
    side.samples = std::move(samples.vertices);
    side.sample_weights = std::move(samples.weights);
  }
  return side;
}

namespace {

LearnedMatchQuality Quality(const Eigen::MatrixXd& C, const LearnedMatchSide& source, const LearnedMatchSide& target) {
  LearnedMatchQuality q;
  const double target_norm = target.coefficients.squaredNorm();
  q.feature_residual = target_norm > 0 ? (C * source.coefficients - target.coefficients).squaredNorm() / target_norm : 0;
  const Eigen::MatrixXd gram = C.transpose() * C - Eigen::MatrixXd::Identity(C.cols(), C.cols());
  q.orthogonality_error = gram.norm() / std::sqrt(static_cast<double>(C.cols()));
  return q;
}

}  // namespace

absl::StatusOr<LearnedMatch> LearnedMatcher::Match(const LearnedMatchSide& source, const MeshOperators& source_ops,
                                                   const LearnedMatchSide& target, const MeshOperators& target_ops,
                                                   const LearnedMatchOptions& options) const {
  MESHAE_RETURN_IF_ERROR(CheckLearnedMatchOptions(options));
  if (source.num_vertices != source_ops.num_vertices() || target.num_vertices != target_ops.num_vertices()) {
    return absl::InvalidArgumentError("learned matcher: a side was prepared for another mesh");
  }
  if (source.zoomout_samples != options.zoomout_samples || target.zoomout_samples != options.zoomout_samples) {
    return absl::InvalidArgumentError("learned matcher: a side was prepared under other ZoomOut samples");
  }
  const int k = config_.k;
  if (source_ops.k() < std::max(k, options.zoomout_k_end) || target_ops.k() < std::max(k, options.zoomout_k_end)) {
    return absl::InvalidArgumentError("learned matcher: the operators have too few eigenpairs");
  }
  MESHAE_RETURN_IF_ERROR(CheckCancel(options.cancel));
  LearnedMatch match;
  Stopwatch watch;
  Eigen::MatrixXd C_learned;  // init kFunctionalMap
  if (options.init == LearnedMapInit::kFeatures) {
    MESHAE_ASSIGN_OR_RETURN(match.raw_target_to_source,
                            NearestNeighbors(source.features.cast<double>(), target.features.cast<double>(),
                                             options.nearest_neighbors));
  } else {
    Eigen::MatrixXd C;
    try {
      torch::NoGradGuard no_grad;
      const torch::Tensor a_s = nn::ToTensor(source.coefficients).to(torch::kFloat64);
      const torch::Tensor a_t = nn::ToTensor(target.coefficients).to(torch::kFloat64);
      const torch::Tensor evals_s = torch::from_blob(const_cast<double*>(source_ops.evals.data()), {k}, torch::kFloat64);
      const torch::Tensor evals_t = torch::from_blob(const_cast<double*>(target_ops.evals.data()), {k}, torch::kFloat64);
      const torch::Tensor c = nn::SolveFunctionalMapLayer(a_s, a_t, nn::ResolventMask(evals_s, evals_t), {config_.mu});
      C = nn::ToEigen(c);
    } catch (const c10::Error& e) {
      return absl::InternalError(absl::StrCat("learned matcher functional map: ", e.what_without_backtrace()));
    }
    if (options.raw_map || options.zoomout_k_end == 0) {
      MESHAE_ASSIGN_OR_RETURN(match.raw_target_to_source, PointMapFromFunctionalMap(C, source_ops.evecs, target_ops.evecs,
                                                                                    options.nearest_neighbors));
    }
    C_learned = std::move(C);
  }
  match.seconds.raw = watch.Lap();
  if (options.zoomout_k_end == 0) {
    match.target_to_source = match.raw_target_to_source;
  } else {
    ZoomOutOptions zoomout;
    zoomout.k_start = options.zoomout_k_start;
    zoomout.k_end = options.zoomout_k_end;
    zoomout.step = options.zoomout_step;
    zoomout.nearest_neighbors = options.nearest_neighbors;
    zoomout.cancel = options.cancel;
    ZoomOutSamples samples;
    samples.source = source.samples;
    samples.target = target.samples;
    samples.target_weights = target.sample_weights;
    const bool from_learned_map = match.raw_target_to_source.empty() && zoomout.k_start <= C_learned.rows();
    if (match.raw_target_to_source.empty() && !from_learned_map) {  // k_start beyond the learned map's size
      MESHAE_ASSIGN_OR_RETURN(match.raw_target_to_source, PointMapFromFunctionalMap(
                                                              C_learned, source_ops.evecs, target_ops.evecs,
                                                              options.nearest_neighbors));
    }
    // The leading block of a functional map is the map between the leading eigenfunctions.
    MESHAE_ASSIGN_OR_RETURN(
        ZoomOutResult refined,
        from_learned_map
            ? ZoomOut(C_learned.topLeftCorner(zoomout.k_start, zoomout.k_start), source_ops.evecs, target_ops.evecs,
                      target_ops.mass, zoomout, samples)
            : ZoomOutFromPointMap(match.raw_target_to_source, source_ops.evecs, target_ops.evecs, target_ops.mass,
                                  zoomout, samples));
    match.target_to_source = std::move(refined.target_to_source);
    match.C_source_to_target = std::move(refined.C_source_to_target);
  }
  match.seconds.zoomout = watch.Lap();
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd C_k,
                          FunctionalMapFromPointMap(match.target_to_source, source_ops.evecs, target_ops.evecs,
                                                    target_ops.mass, k, k));
  if (options.zoomout_k_end == 0) match.C_source_to_target = C_k;
  match.quality = Quality(C_k, source, target);
  return match;
}

absl::StatusOr<LearnedMatch> LearnedMatcher::Match(const TriMesh& source, const MeshOperators& source_ops,
                                                   const TriMesh& target, const MeshOperators& target_ops,
                                                   const LearnedMatchOptions& options) const {
  Stopwatch watch;
  absl::StatusOr<LearnedMatchSide> t;
  std::thread target_side;
  // The two sides are independent: on two threads a match takes one network pass of wall time, not two.
  if (options.parallel_sides) target_side = std::thread([&] { t = PrepareSide(target, target_ops, options); });
  absl::StatusOr<LearnedMatchSide> s = PrepareSide(source, source_ops, options);
  if (target_side.joinable()) {
    target_side.join();
  } else {
    t = PrepareSide(target, target_ops, options);
  }
  MESHAE_RETURN_IF_ERROR(s.status());
  MESHAE_RETURN_IF_ERROR(t.status());
  const double features = watch.Seconds();
  MESHAE_ASSIGN_OR_RETURN(LearnedMatch match, Match(*s, source_ops, *t, target_ops, options));
  match.seconds.features = features;
  return match;
}

}  // namespace meshae
