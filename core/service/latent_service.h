// What the server does, without gRPC (docs/design.md section 9): Encode, Decode, Combine (interpolation is a
// combination), Match, over the models of a ModelStore. server/ translates protobuf and gRPC status to and from
// these calls; tests drive them directly.
//
// Encode of a mesh: ingest (core/mesh/mesh_ingest.h, once) -> area-normalise -> operators (OperatorCache, keyed
// by content) -> match to each template of the model (axiomatic: WKS + orientation + ZoomOut; with the model's
// learned matcher when it was trained on learned maps) and keep the best by the matcher's score -> Ytilde_s =
// C_ts Ytilde_t -> the model's encoder -> z.
// Decode: z -> the model's decoder on a template -> optional de-normalisation.
// Every call takes a CancelCheck, consulted between stages, so that a deadline or a cancelled RPC stops the work
// (the check's status is returned: CANCELLED or DEADLINE_EXCEEDED).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/fmap/axiomatic_matching.h"
#include "core/mesh/mesh_ingest.h"
#include "core/mesh/normalization.h"
#include "core/common/cancel_check.h"
#include "core/mesh/tri_mesh.h"
#include "core/model/latent_codec.h"
#include "core/model/learned_matcher.h"
#include "core/nn/matmul_precision.h"
#include "core/spectral/operator_cache.h"
#include "core/store/model_store.h"

namespace meshae {


struct LatentCode {
  std::string model;
  int64_t model_version = 0;
  Eigen::MatrixXd values;  // k2 by F
};

struct StageSeconds {
  double operators = 0;
  double match = 0;
  double model = 0;
  double total = 0;
  bool operators_cached = false;
};

struct EncodeResult {
  LatentCode code;
  int template_index = 0;
  std::string template_category;
  SimilarityTransform normalization;  // removed from the input
  MatchQuality match_quality;
  StageSeconds seconds;
  int64_t vertices = 0;
};

struct DecodeResult {
  TriMesh mesh;  // on the template's connectivity
  std::string template_category;
  StageSeconds seconds;
};

// How Match matches: kDefault uses the named model's learned matcher when it has one and axiomatic matching
// otherwise; kAxiomatic always matches axiomatically; kLearned needs a model with a matcher.
enum class MatchMethod { kDefault, kAxiomatic, kLearned };
// "" -> kDefault, "axiomatic", "learned"; InvalidArgument otherwise.
absl::StatusOr<MatchMethod> ParseMatchMethod(std::string_view name);

struct MatchResult {
  std::vector<int> target_to_source;
  Eigen::MatrixXd C_source_to_target;
  MatchQuality quality;
  std::string method;  // "axiomatic" or "learned"
  StageSeconds seconds;
};

struct LatentServiceOptions {
  // Applied once to every mesh that is not yet an IngestedMesh (caps included); the server ingests its requests'
  // meshes under this same policy.
  MeshIngestPolicy ingest;
  AxiomaticMatchOptions match = RecommendedAxiomaticMatchOptions();
  LearnedMatchOptions learned_match;  // Match with a learned matcher
  // Match computes the two meshes' operators on two threads (one eigensolve of wall time instead of two); false:
  // one after the other on the calling thread.
  bool parallel_match_inputs = true;
  int eigensolver_threads = 1;
  // Codes larger than this many entries are refused (a code is k2 by F: 45 x 22 for the FAUST autoencoder).
  int64_t max_code_entries = 1 << 20;
  int max_combination_inputs = 256;
  // The autoencoders' products: unset, each model in the precision it was trained in (CodecLoadOptions in
  // codec_loader.h); set, every model in this one.
  std::optional<nn::MatmulPrecision> matmul_precision;
};

class LatentService {
 public:
  // `store` and `cache` must outlive the service.
  LatentService(ModelStore* store, OperatorCache* cache, LatentServiceOptions options = {});

  // `mesh` in the caller's coordinates. `template_category` empty: every template is tried. NotFound for an
  // unknown model, version or category; InvalidArgument for a mesh too small to match (fewer vertices than the
  // matching needs eigenpairs); errors of the pipeline stages otherwise.
  absl::StatusOr<EncodeResult> Encode(const std::string& model, int64_t version, const IngestedMesh& mesh,
                                      const std::string& template_category, const CancelCheck& cancel) const;
  // The same for a mesh not yet ingested: options().ingest's validation first (InvalidArgument naming the issue).
  absl::StatusOr<EncodeResult> Encode(const std::string& model, int64_t version, const TriMesh& mesh,
                                      const std::string& template_category, const CancelCheck& cancel) const;

  // NotFound for an unknown model/version/category; FailedPrecondition for a code the model did not produce
  // (another model name or version); InvalidArgument for a code of the wrong shape or with non-finite values.
  // `template_category` empty: the model's first template.
  absl::StatusOr<DecodeResult> Decode(const LatentCode& code, const std::string& template_category,
                                      const std::optional<SimilarityTransform>& denormalize,
                                      const CancelCheck& cancel) const;

  // That `code` is one the store's model can decode: a version > 0 (InvalidArgument otherwise), a model and
  // version the store serves (NotFound), the model's latent shape and finite values (InvalidArgument).
  absl::Status CheckCode(const LatentCode& code) const;

  // sum_i weights[i] codes[i]. InvalidArgument for no codes, a weight count that differs, non-finite weights, or
  // codes of different shapes; FailedPrecondition for codes of different models or versions.
  absl::StatusOr<LatentCode> Combine(const std::vector<LatentCode>& codes, const std::vector<double>& weights) const;

  // Both meshes in any frame; `model` may be empty (axiomatic matching, no model involved). With a model that has a
  // learned matcher (a matcher model), its learned maps unless `method` says axiomatic. NotFound for an unknown
  // model; FailedPrecondition for method learned without such a model.
  absl::StatusOr<MatchResult> Match(const IngestedMesh& source, const IngestedMesh& target, const std::string& model,
                                    int64_t version, const CancelCheck& cancel,
                                    MatchMethod method = MatchMethod::kDefault) const;
  absl::StatusOr<MatchResult> Match(const TriMesh& source, const TriMesh& target, const std::string& model,
                                    int64_t version, const CancelCheck& cancel,
                                    MatchMethod method = MatchMethod::kDefault) const;

  // The served model and its codec (built on first use and kept while the store serves that version).
  struct ServedModel {
    std::shared_ptr<const StoredModel> stored;
    std::shared_ptr<const LatentCodec> codec;
    // Each template's side of the match (PrepareMatchSide under options().match), prepared once per version.
    std::shared_ptr<const std::vector<MatchSide>> template_sides;  // null for a model without a basis
    std::shared_ptr<const LearnedMatcher> matcher;  // a model with a learned matcher; null otherwise
    // With a matcher and a basis: each template's learned side (PrepareSide under options().learned_match).
    std::shared_ptr<const std::vector<LearnedMatchSide>> learned_template_sides;
  };
  // `codec` is null for a kind that serves no codes (a matcher).
  absl::StatusOr<ServedModel> Resolve(const std::string& model, int64_t version) const;
  // Resolve, FailedPrecondition for a model that serves no codes.
  absl::StatusOr<ServedModel> ResolveCodec(const std::string& model, int64_t version) const;

  // What Encode and Decode serve `stored` in under this service's options, without loading it (ServedArithmetic:
  // "double", "float32" or "bfloat16"); empty when it cannot be served (its Resolve says why).
  std::string ServedArithmeticOf(const StoredModel& stored) const;

  ModelStore& store() const { return *store_; }
  const LatentServiceOptions& options() const { return options_; }

 private:
  struct PreparedMesh {
    TriMesh mesh;  // area-normalised
    SimilarityTransform normalization;
    std::shared_ptr<const MeshOperators> ops;
    bool cached = false;
  };
  // Normalises the mesh and gets its operators (cached); `cancel` reaches into the eigensolve.
  absl::StatusOr<PreparedMesh> Prepare(const IngestedMesh& mesh, MeshOperatorOptions op_options, const char* which,
                                       const CancelCheck& cancel) const;
  // `encoder_k_eig` > 0: the model's encoder is learned and runs DiffusionNet on the input (that many
  // eigenpairs, and gradient operators).
  // `matcher`: the operators it needs too (gradients, its eigenpairs).
  MeshOperatorOptions OperatorOptionsFor(const SavedBasis* basis, int encoder_k_eig = 0,
                                         const LearnedMatcher* matcher = nullptr) const;
  // CheckCode's checks, returning the model that will decode the code.
  absl::StatusOr<ServedModel> ResolveCode(const LatentCode& code) const;

  ModelStore* store_;
  OperatorCache* cache_;
  const LatentServiceOptions options_;
  mutable std::mutex codecs_mutex_;
  // Keyed by the StoredModel's directory and valid for that one StoredModel (the load it was built from): a
  // version's codec lives as long as the store serves that load of it.
  struct Prepared {
    std::shared_ptr<const StoredModel> stored;
    std::shared_ptr<const LatentCodec> codec;
    std::shared_ptr<const std::vector<MatchSide>> template_sides;
    std::shared_ptr<const LearnedMatcher> matcher;
    std::shared_ptr<const std::vector<LearnedMatchSide>> learned_template_sides;
  };
  mutable std::map<std::string, Prepared> codecs_;
};

}  // namespace meshae
