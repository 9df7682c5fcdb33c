// Builds a SavedBasis (core/model/saved_basis.h) from shapes of a dataset: read and area-normalise every shape,
// compute its operators, get a point map for every edge of the map network (ground truth or axiomatic matching),
// then the CLB/CCLB (core/fmap/latent_basis.h). This is what `meshae-lab fmn`, `codec-eval` and the server's
// Train of a linear model run; progress and cancellation go through one callback so that a long-running job can
// report and stop between steps.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/fmap/axiomatic_matching.h"
#include "core/fmap/latent_basis.h"
#include "core/model/learned_matcher.h"
#include "core/model/saved_basis.h"
#include "core/spectral/operator_cache.h"

namespace meshae {

namespace distributed {
class DataParallelGroup;  // core/distributed/data_parallel.h
}  // namespace distributed

enum class PointMapSource {
  kGroundTruth,  // the dataset's correspondence within a category; links between templates of different
                 // categories (no ground truth exists there) are matched axiomatically
  kAxiomatic,    // every edge matched with MatchAxiomatic (no labels needed)
  kLearned,      // a learned matcher (BasisBuildOptions::matcher) within a category, no labels needed; links
                 // between templates of different categories are matched axiomatically, as with kGroundTruth
};
const char* PointMapSourceName(PointMapSource source);  // "gt", "axiomatic", "learned"
// InvalidArgument naming the accepted values.
absl::StatusOr<PointMapSource> ParsePointMapSource(std::string_view name);

struct BasisBuildOptions {
  int k1 = 48;
  int k2 = 45;
  PointMapSource maps = PointMapSource::kGroundTruth;
  AxiomaticMatchOptions match = RecommendedAxiomaticMatchOptions();
  LatentBasisOptions latent;  // its k1 and k2 are overridden by the two above
  // Several categories: solve each category's CLB alone and align them through the template links
  // (SolveCategoryAlignedLatentBasis), so that poor links between categories cannot take latent dimensions
  // away from a category. false: one joint eigenproblem over the whole network (docs/design.md section 4 as
  // written; right when the links are as good as the maps inside a category).
  bool align_categories = true;
  int threads = 1;            // eigensolver threads
  // Operators stored with each template: enough eigenpairs for matching new shapes to it (ZoomOut's end) and
  // for DiffusionNet (128), with tangent frames and gradients.
  int template_k_eig = 128;
  MeshReadOptions mesh_read;
  // maps kLearned: the matcher and how it matches (its ZoomOut). Required for kLearned, ignored otherwise.
  std::shared_ptr<const LearnedMatcher> matcher;
  LearnedMatchOptions learned_match;
  // Shared cache (a server's or a command's); null: a private one for this build.
  OperatorCache* cache = nullptr;
  // A data-parallel training's group (docs/design.md section 14): every rank builds the same basis, but each
  // shape's operators are computed by one rank (into the cache's disk tier, which the ranks must share for this
  // to save work: a rank finding another's entry missing computes it) and each edge's point map by one rank (sent
  // to the others through the rendezvous store). Null: everything here.
  std::shared_ptr<distributed::DataParallelGroup> parallel;
};

// The largest k1 a build accepts: the eigensolves and the dense k1 x k1 blocks of the map network grow fast past it.
inline constexpr int kMaxBasisSize = 512;

// InvalidArgument naming the option: need 1 <= k2 <= k1 <= kMaxBasisSize, template_k_eig >= k1, threads >= 1, a
// matcher for learned maps.
absl::Status CheckBasisBuildOptions(const BasisBuildOptions& options);
// The same but the matcher's presence, for a training that trains its matcher before the basis
// (core/service/model_trainer.h).
absl::Status CheckBasisBuildSettings(const BasisBuildOptions& options);

struct BasisBuildProgress {
  std::string stage;  // "operators" (reading included), "maps", "basis"
  int64_t step = 0;   // 1-based within the stage
  int64_t total = 0;
  std::string item;   // the shape or edge being worked on
};
// Called before every step; a non-OK return stops the build, which returns that status (e.g. Cancelled).
using BasisBuildProgressCallback = std::function<absl::Status(const BasisBuildProgress&)>;

struct BasisBuildReport {
  std::vector<std::string> shape_names;  // network order
  std::vector<std::string> added_templates;  // templates not among the requested shapes, added because the
                                             // network needs them
  int edges = 0;                         // directed
  int ground_truth_edges = 0;
  int axiomatic_edges = 0;
  int learned_edges = 0;
  double consistency_error = 0;
  double clb_constraint_error = 0;
  // Joint CLB: the k1 smallest eigenvalues of W; category-aligned: each column's energy under W (unsorted;
  // see SolveCategoryAlignedLatentBasis).
  Eigen::VectorXd w_eigenvalues;
  bool dense_solve = false;
  bool category_aligned = false;  // SolveCategoryAlignedLatentBasis used (several categories, aligned)
  struct Seconds {
    double read = 0, operators = 0, maps = 0, basis = 0, total = 0;
  } seconds;
};

struct BuiltBasis {
  SavedBasis basis;
  BasisBuildReport report;
};

// `shapes`: dataset shape indices forming the network (a split's train list); duplicates are refused. The
// template of every category present is added when missing. InvalidArgument for an empty list, an index out of
// range, k1/k2 out of range or template_k_eig < k1; FailedPrecondition for ground-truth maps on a dataset without
// ground truth; the errors of reading, operators, matching and the latent basis solvers otherwise, naming the
// shape or edge.
absl::StatusOr<BuiltBasis> BuildLatentBasis(const Dataset& dataset, const std::vector<int>& shapes,
                                            const BasisBuildOptions& options = {},
                                            const BasisBuildProgressCallback& progress = nullptr);

// Operators for a network shape under `options` (k1 eigenpairs for ground truth; what matching needs for
// axiomatic maps). Exposed so that callers scoring held-out shapes compute the same ones.
MeshOperatorOptions NetworkShapeOperatorOptions(const BasisBuildOptions& options);
// Operators stored with templates (template_k_eig, at least k1 and what matching needs; with gradients).
MeshOperatorOptions TemplateOperatorOptions(const BasisBuildOptions& options);

}  // namespace meshae
