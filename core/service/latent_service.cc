#include "core/service/latent_service.h"

#include <thread>

#include "core/common/quoted.h"
#include "core/service/matcher_kind.h"
#include "core/service/model_kinds.h"

#include "core/service/codec_loader.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "spdlog/spdlog.h"
#include "core/common/status_macros.h"
#include "core/common/timer.h"

namespace meshae {
namespace {

absl::StatusOr<int> TemplateByCategory(const SavedBasis& basis, const std::string& category) {
  if (category.empty()) return 0;
  return basis.TemplateIndex(category);
}

}  // namespace

LatentService::LatentService(ModelStore* store, OperatorCache* cache, LatentServiceOptions options)
    : store_(store), cache_(cache), options_(std::move(options)) {}

std::string LatentService::ServedArithmeticOf(const StoredModel& stored) const {
  absl::StatusOr<std::string> arithmetic =
      ServedArithmetic(stored.manifest, CodecLoadOptions{options_.matmul_precision});
  return arithmetic.ok() ? *arithmetic : std::string();
}

absl::StatusOr<LatentService::ServedModel> LatentService::Resolve(const std::string& model, int64_t version) const {
  if (model.empty()) return absl::InvalidArgumentError("no model named in the request");
  MESHAE_ASSIGN_OR_RETURN(std::shared_ptr<const StoredModel> stored, store_->Get(model, version));
  ServedModel served{stored, nullptr, nullptr, nullptr, nullptr};
  {
    std::lock_guard<std::mutex> lock(codecs_mutex_);
    // The cached codec must be of this very load of the version: a directory that was removed and filled again
    // (a copied model under a number that was free again) is another StoredModel, and gets its own codec.
    if (auto it = codecs_.find(stored->directory); it != codecs_.end() && it->second.stored == stored) {
      served.codec = it->second.codec;
      served.template_sides = it->second.template_sides;
      served.matcher = it->second.matcher;
      served.learned_template_sides = it->second.learned_template_sides;
      return served;
    }
  }
  // Any kind the registry knows; FailedPrecondition for kinds this build cannot serve.
  MESHAE_ASSIGN_OR_RETURN(const ModelKind kind, StoredModelKind(stored->manifest));
  const ModelKindInfo& info = KindInfo(kind);
  Prepared prepared{stored, nullptr, nullptr, nullptr, nullptr};
  if (info.serves_codes) {
    MESHAE_ASSIGN_OR_RETURN(prepared.codec, LoadLatentCodec(*stored, CodecLoadOptions{options_.matmul_precision}));
    spdlog::info("model {} version {}: {} arithmetic", stored->manifest.name, stored->manifest.version,
                 prepared.codec->arithmetic());
  }
  {
    // A matcher model's own matcher, or the one a model trained on learned maps carries.
    absl::StatusOr<std::shared_ptr<const LearnedMatcher>> matcher =
        info.load_matcher != nullptr ? info.load_matcher(*stored) : LoadEmbeddedMatcher(*stored);
    if (!matcher.ok()) return Annotate(matcher.status(), absl::StrCat("model ", model));
    prepared.matcher = *std::move(matcher);
  }
  if (prepared.matcher != nullptr && stored->basis != nullptr) {
    auto sides = std::make_shared<std::vector<LearnedMatchSide>>();
    for (const BasisTemplate& t : stored->basis->templates) {
      absl::StatusOr<LearnedMatchSide> side = prepared.matcher->PrepareSide(t.mesh, t.operators, options_.learned_match);
      if (!side.ok()) return Annotate(side.status(), absl::StrCat("template '", t.category, "' (learned matcher)"));
      sides->push_back(*std::move(side));
    }
    prepared.learned_template_sides = std::move(sides);
  }
  if (stored->basis != nullptr) {
    auto sides = std::make_shared<std::vector<MatchSide>>();
    for (const BasisTemplate& t : stored->basis->templates) {
      absl::StatusOr<MatchSide> side = PrepareMatchSide(t.mesh, t.operators, options_.match);
      if (!side.ok()) return Annotate(side.status(), absl::StrCat("template '", t.category, "'"));
      sides->push_back(*std::move(side));
    }
    prepared.template_sides = std::move(sides);
  }
  std::lock_guard<std::mutex> lock(codecs_mutex_);
  // Versions the store no longer serves (only this map still holds them) drop out here, so the map stays as small
  // as the store.
  for (auto it = codecs_.begin(); it != codecs_.end();) {
    it = it->second.stored.use_count() == 1 && it->first != stored->directory ? codecs_.erase(it) : std::next(it);
  }
  const Prepared& kept = codecs_.insert_or_assign(stored->directory, std::move(prepared)).first->second;
  served.codec = kept.codec;
  served.template_sides = kept.template_sides;
  served.matcher = kept.matcher;
  served.learned_template_sides = kept.learned_template_sides;
  return served;
}

absl::StatusOr<LatentService::ServedModel> LatentService::ResolveCodec(const std::string& model,
                                                                       int64_t version) const {
  MESHAE_ASSIGN_OR_RETURN(ServedModel served, Resolve(model, version));
  if (served.codec == nullptr || served.stored->basis == nullptr) {
    return absl::FailedPreconditionError(absl::StrCat("model ", model, " version ", served.stored->manifest.version,
                                                      " is a ", served.stored->manifest.kind,
                                                      " model: it serves Match, not codes"));
  }
  return served;
}

MeshOperatorOptions LatentService::OperatorOptionsFor(const SavedBasis* basis, int encoder_k_eig,
                                                     const LearnedMatcher* matcher) const {
  MeshOperatorOptions ops = MatchingOperatorOptions(options_.match, options_.eigensolver_threads);
  if (matcher != nullptr) {
    const MeshOperatorOptions learned = matcher->OperatorOptions(options_.learned_match, options_.eigensolver_threads);
    ops.k_eig = std::max(ops.k_eig, learned.k_eig);
    ops.compute_gradients = true;
  }
  if (basis != nullptr) {
    ops.k_eig = std::max(ops.k_eig, basis->config.k1);
  }
  if (encoder_k_eig > 0) {
    ops.k_eig = std::max(ops.k_eig, encoder_k_eig);
    ops.compute_gradients = true;
  }
  return ops;
}

absl::StatusOr<LatentService::PreparedMesh> LatentService::Prepare(const IngestedMesh& ingested,
                                                                   MeshOperatorOptions op_options, const char* which,
                                                                   const CancelCheck& cancel) const {
  op_options.eigensolver.cancel = cancel;
  const TriMesh& mesh = ingested.mesh();
  if (mesh.num_vertices() <= op_options.k_eig) {
    return absl::InvalidArgumentError(absl::StrCat(which, ": ", mesh.num_vertices(),
                                                   " vertices; matching needs more than ", op_options.k_eig,
                                                   " (its eigenbasis size)"));
  }
  PreparedMesh prepared;
  prepared.mesh = mesh;
  MESHAE_ASSIGN_OR_RETURN(prepared.normalization, NormalizeArea(prepared.mesh));
  const int64_t misses_before = cache_->stats().misses;
  absl::StatusOr<std::shared_ptr<const MeshOperators>> ops = cache_->GetOrCompute(prepared.mesh, op_options);
  if (!ops.ok()) return Annotate(ops.status(), absl::StrCat(which, " operators"));
  prepared.ops = *std::move(ops);
  // Approximate under concurrency (another request's miss can land in between); it is a timing label only.
  prepared.cached = cache_->stats().misses == misses_before;
  return prepared;
}

absl::StatusOr<EncodeResult> LatentService::Encode(const std::string& model, int64_t version, const TriMesh& mesh,
                                                   const std::string& template_category,
                                                   const CancelCheck& cancel) const {
  MESHAE_ASSIGN_OR_RETURN(const IngestedMesh ingested, IngestMesh(mesh, options_.ingest, "input mesh"));
  return Encode(model, version, ingested, template_category, cancel);
}

absl::StatusOr<EncodeResult> LatentService::Encode(const std::string& model, int64_t version,
                                                   const IngestedMesh& mesh, const std::string& template_category,
                                                   const CancelCheck& cancel) const {
  Stopwatch total, stage;
  MESHAE_RETURN_IF_ERROR(CheckCancel(cancel));
  MESHAE_ASSIGN_OR_RETURN(const ServedModel served, ResolveCodec(model, version));
  const SavedBasis& basis = *served.stored->basis;
  std::vector<int> candidates;
  if (template_category.empty()) {
    for (int t = 0; t < static_cast<int>(basis.templates.size()); ++t) candidates.push_back(t);
  } else {
    MESHAE_ASSIGN_OR_RETURN(const int t, basis.TemplateIndex(template_category));
    candidates.push_back(t);
  }
  MESHAE_ASSIGN_OR_RETURN(const PreparedMesh prepared,
                          Prepare(mesh, OperatorOptionsFor(&basis, served.codec->encoder_k_eig(), served.matcher.get()),
                                  "input mesh", cancel));
  EncodeResult result;
  result.seconds.operators = stage.Lap();
  result.seconds.operators_cached = prepared.cached;
  result.vertices = mesh.num_vertices();
  result.normalization = prepared.normalization;

  double best_score = std::numeric_limits<double>::infinity();
  std::vector<int> best_map;
  AxiomaticMatchOptions match_options = options_.match;
  match_options.cancel = cancel;
  LearnedMatchOptions learned_options = options_.learned_match;
  learned_options.cancel = cancel;
  learned_options.raw_map = false;  // only the refined map is used
  // A model built on learned maps matches its input with the same matcher (its side prepared once for all
  // templates); the templates are ranked by that matcher's own quality score.
  std::optional<LearnedMatchSide> input_side;
  if (served.matcher != nullptr) {
    MESHAE_ASSIGN_OR_RETURN(input_side, served.matcher->PrepareSide(prepared.mesh, *prepared.ops, learned_options));
  }
  for (int t : candidates) {
    MESHAE_RETURN_IF_ERROR(CheckCancel(cancel));
    const BasisTemplate& tmpl = basis.templates[t];
    const std::string where = absl::StrCat("matching to template '", tmpl.category, "'");
    double score = 0;
    MatchQuality quality;
    std::vector<int> map;
    if (input_side) {
      absl::StatusOr<LearnedMatch> match = served.matcher->Match((*served.learned_template_sides)[t], tmpl.operators,
                                                                 *input_side, *prepared.ops, learned_options);
      if (!match.ok()) return Annotate(match.status(), where);
      quality.descriptor_residual = match->quality.feature_residual;
      quality.orthogonality_error = match->quality.orthogonality_error;
      score = quality.selection_score();  // the score the answer reports
      map = std::move(match->target_to_source);
    } else {
      absl::StatusOr<AxiomaticMatch> match =
          MatchAxiomatic((*served.template_sides)[t], tmpl.operators, prepared.mesh, *prepared.ops, match_options);
      if (!match.ok()) return Annotate(match.status(), where);
      score = match->quality.selection_score();
      quality = match->quality;
      map = std::move(match->target_to_source);
    }
    if (score < best_score || best_map.empty()) {
      best_score = score;
      result.template_index = t;
      result.template_category = tmpl.category;
      result.match_quality = quality;
      best_map = std::move(map);
    }
  }
  result.seconds.match = stage.Lap();
  MESHAE_RETURN_IF_ERROR(CheckCancel(cancel));
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd Ytilde_s,
                          ShapeLatentBasis(served.codec->basis(), result.template_index, *prepared.ops, best_map));
  MESHAE_ASSIGN_OR_RETURN(result.code.values, served.codec->Encode(*prepared.ops, Ytilde_s, prepared.mesh.V));
  result.code.model = served.stored->manifest.name;
  result.code.model_version = served.stored->manifest.version;
  result.seconds.model = stage.Lap();
  result.seconds.total = total.Seconds();
  return result;
}

absl::StatusOr<DecodeResult> LatentService::Decode(const LatentCode& code, const std::string& template_category,
                                                   const std::optional<SimilarityTransform>& denormalize,
                                                   const CancelCheck& cancel) const {
  Stopwatch total;
  MESHAE_RETURN_IF_ERROR(CheckCancel(cancel));
  MESHAE_ASSIGN_OR_RETURN(const ServedModel served, ResolveCode(code));
  const SavedBasis& basis = *served.stored->basis;
  if (denormalize && (!(denormalize->scale > 0) || !std::isfinite(denormalize->scale) ||
                      !denormalize->center.allFinite())) {
    return absl::InvalidArgumentError("de-normalisation needs a finite centre and a positive finite scale");
  }
  MESHAE_ASSIGN_OR_RETURN(const int t, TemplateByCategory(basis, template_category));
  MESHAE_ASSIGN_OR_RETURN(VertexMatrix V, served.codec->Decode(t, code.values));
  DecodeResult result;
  result.mesh.V = denormalize ? denormalize->Undo(V) : std::move(V);
  result.mesh.F = basis.templates[t].mesh.F;
  result.template_category = basis.templates[t].category;
  result.seconds.model = result.seconds.total = total.Seconds();
  return result;
}

absl::Status LatentService::CheckCode(const LatentCode& code) const { return ResolveCode(code).status(); }

absl::StatusOr<LatentService::ServedModel> LatentService::ResolveCode(const LatentCode& code) const {
  if (code.model_version <= 0) {
    return absl::InvalidArgumentError("the code names no model version; codes carry the version that made them");
  }
  MESHAE_ASSIGN_OR_RETURN(const ServedModel served, ResolveCodec(code.model, code.model_version));
  const int rows = served.codec->code_rows(), cols = served.codec->code_cols();
  if (code.values.rows() != rows || code.values.cols() != cols) {
    return absl::InvalidArgumentError(absl::StrCat("code is ", code.values.rows(), " by ", code.values.cols(),
                                                   "; model ", code.model, " v", code.model_version, " takes ", rows,
                                                   " by ", cols));
  }
  if (!code.values.allFinite()) return absl::InvalidArgumentError("code has non-finite values");
  return served;
}

absl::StatusOr<LatentCode> LatentService::Combine(const std::vector<LatentCode>& codes,
                                                  const std::vector<double>& weights) const {
  if (codes.empty()) return absl::InvalidArgumentError("no codes to combine");
  if (static_cast<int>(codes.size()) > options_.max_combination_inputs) {
    return absl::InvalidArgumentError(absl::StrCat(codes.size(), " codes to combine; at most ",
                                                   options_.max_combination_inputs));
  }
  if (weights.size() != codes.size()) {
    return absl::InvalidArgumentError(absl::StrCat(weights.size(), " weights for ", codes.size(), " codes"));
  }
  LatentCode out;
  out.model = codes[0].model;
  out.model_version = codes[0].model_version;
  out.values = Eigen::MatrixXd::Zero(codes[0].values.rows(), codes[0].values.cols());
  for (size_t i = 0; i < codes.size(); ++i) {
    if (!std::isfinite(weights[i])) return absl::InvalidArgumentError(absl::StrCat("weight ", i, " is not finite"));
    if (codes[i].model != out.model || codes[i].model_version != out.model_version) {
      return absl::FailedPreconditionError(absl::StrCat("code ", i, " is from model ", codes[i].model, " v",
                                                        codes[i].model_version, ", code 0 from ", out.model, " v",
                                                        out.model_version, ": codes of different models do not mix"));
    }
    if (codes[i].values.rows() != out.values.rows() || codes[i].values.cols() != out.values.cols()) {
      return absl::InvalidArgumentError(absl::StrCat("code ", i, " is ", codes[i].values.rows(), " by ",
                                                     codes[i].values.cols(), ", code 0 is ", out.values.rows(),
                                                     " by ", out.values.cols()));
    }
    out.values += weights[i] * codes[i].values;
  }
  // Codes travel and decode as float: a sum beyond float's range would arrive as infinities.
  if (!out.values.allFinite() || out.values.cwiseAbs().maxCoeff() > std::numeric_limits<float>::max()) {
    return absl::InvalidArgumentError("the combination overflows the float range of a code");
  }
  return out;
}

absl::StatusOr<MatchResult> LatentService::Match(const TriMesh& source, const TriMesh& target,
                                                 const std::string& model, int64_t version,
                                                 const CancelCheck& cancel, MatchMethod method) const {
  MESHAE_ASSIGN_OR_RETURN(const IngestedMesh s, IngestMesh(source, options_.ingest, "source mesh"));
  MESHAE_ASSIGN_OR_RETURN(const IngestedMesh t, IngestMesh(target, options_.ingest, "target mesh"));
  return Match(s, t, model, version, cancel, method);
}

absl::StatusOr<MatchResult> LatentService::Match(const IngestedMesh& source, const IngestedMesh& target,
                                                 const std::string& model, int64_t version,
                                                 const CancelCheck& cancel, MatchMethod method) const {
  Stopwatch total, stage;
  MESHAE_RETURN_IF_ERROR(CheckCancel(cancel));
  // A named model must exist; its learned matcher, when it has one, matches unless the caller asks for axiomatic.
  std::shared_ptr<const LearnedMatcher> matcher;
  if (!model.empty()) {
    MESHAE_ASSIGN_OR_RETURN(const ServedModel served, Resolve(model, version));
    matcher = served.matcher;
  }
  if (method == MatchMethod::kLearned && matcher == nullptr) {
    return absl::FailedPreconditionError(
        model.empty() ? std::string("method learned needs a model with a learned matcher; none was named")
                      : absl::StrCat("method learned: model ", model, " has no learned matcher (a matcher model or "
                                     "one trained on learned maps has)"));
  }
  const bool learned = matcher != nullptr && method != MatchMethod::kAxiomatic;
  const MeshOperatorOptions op_options =
      learned ? matcher->OperatorOptions(options_.learned_match, options_.eigensolver_threads)
              : OperatorOptionsFor(nullptr);
  // The two meshes' operators are independent (their eigensolves most of a match's time): on two threads when
  // the options allow, so one Match takes one eigensolve of wall time.
  // Nothing may escape a thread (std::terminate) or leave one unjoined: each side's exceptions become its status.
  const auto guarded = [&](const IngestedMesh& mesh, const char* which) -> absl::StatusOr<PreparedMesh> {
    try {
      return Prepare(mesh, op_options, which, cancel);
    } catch (const std::exception& e) {
      return absl::InternalError(absl::StrCat(which, ": ", e.what()));
    }
  };
  absl::StatusOr<PreparedMesh> prepared_target;
  std::thread target_thread;
  if (options_.parallel_match_inputs) {
    target_thread = std::thread([&] { prepared_target = guarded(target, "target mesh"); });
  }
  absl::StatusOr<PreparedMesh> prepared_source = guarded(source, "source mesh");
  if (target_thread.joinable()) {
    target_thread.join();
  } else if (prepared_source.ok()) {
    prepared_target = guarded(target, "target mesh");
  }
  MESHAE_RETURN_IF_ERROR(prepared_source.status());
  MESHAE_RETURN_IF_ERROR(prepared_target.status());
  const PreparedMesh& s = *prepared_source;
  const PreparedMesh& t = *prepared_target;
  MatchResult result;
  result.seconds.operators = stage.Lap();
  result.seconds.operators_cached = s.cached && t.cached;
  MESHAE_RETURN_IF_ERROR(CheckCancel(cancel));
  if (learned) {
    LearnedMatchOptions match_options = options_.learned_match;
    match_options.cancel = cancel;
    match_options.raw_map = false;  // not answered: ZoomOut starts from the learned map itself
    MESHAE_ASSIGN_OR_RETURN(LearnedMatch match, matcher->Match(s.mesh, *s.ops, t.mesh, *t.ops, match_options));
    result.target_to_source = std::move(match.target_to_source);
    result.C_source_to_target = std::move(match.C_source_to_target);
    // The learned features are the descriptors here; no orientation term (the features carry orientation).
    result.quality.descriptor_residual = match.quality.feature_residual;
    result.quality.orthogonality_error = match.quality.orthogonality_error;
    result.method = "learned";
  } else {
    AxiomaticMatchOptions match_options = options_.match;
    match_options.cancel = cancel;
    MESHAE_ASSIGN_OR_RETURN(AxiomaticMatch match, MatchAxiomatic(s.mesh, *s.ops, t.mesh, *t.ops, match_options));
    result.target_to_source = std::move(match.target_to_source);
    result.C_source_to_target = std::move(match.C_source_to_target);
    result.quality = match.quality;
    result.method = "axiomatic";
  }
  result.seconds.match = stage.Lap();
  result.seconds.total = total.Seconds();
  return result;
}

absl::StatusOr<MatchMethod> ParseMatchMethod(std::string_view name) {
  if (name.empty()) return MatchMethod::kDefault;
  if (name == "axiomatic") return MatchMethod::kAxiomatic;
  if (name == "learned") return MatchMethod::kLearned;
  return absl::InvalidArgumentError(
      absl::StrCat("match method ", Quoted(name, 32, '\''), ": expected axiomatic, learned or empty (the model's own)"));
}

}  // namespace meshae
