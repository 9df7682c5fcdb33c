// The learned matcher as a servable object (docs/design.md section 8): a trained MatcherNetwork and its config,
// turned into point maps. For a pair, the network gives per-vertex features F_s, F_t; the raw map is the point map
// of the functional map C_st the layer solves from the features' spectral coefficients (or, as an option, sends
// every target vertex to the source vertex whose L2-normalised feature is nearest); mass-weighted
// ZoomOut (farthest-point samples with Voronoi-mass weights) refines it to k_end eigenfunctions. Each match gets
// a quality score from the final map, like the axiomatic matcher's.
//
// Stored as config.json-style keys in a model manifest plus the weights in meshae's checked binary format
// (core/nn/parameter_io.h); see core/service/matcher_kind.h.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/common/cancel_check.h"
#include "core/fmap/nearest_neighbors.h"
#include "core/mesh/tri_mesh.h"
#include "core/model/matcher_config.h"
#include "core/spectral/mesh_operators.h"

namespace meshae {

enum class LearnedMapInit {
  kFeatures,       // nearest L2-normalised feature
  kFunctionalMap,  // nearest point of C_st at k (the layer's solve)
};
std::string_view LearnedMapInitName(LearnedMapInit init);  // "features", "fmap"
absl::StatusOr<LearnedMapInit> ParseLearnedMapInit(std::string_view name);

struct LearnedMatchOptions {
  // The learned functional map by default: the stage-1 loss trains the maps the features induce, not the features'
  // pointwise similarity (on the synthetic test collection, training lowers the fmap-initialised error by half and
  // leaves the feature-initialised one where it was; docs/results.md, "Stage 1"). With the coupling term on, the
  // features are trained pointwise too.
  LearnedMapInit init = LearnedMapInit::kFunctionalMap;
  int zoomout_k_start = 30;  // ZoomOut from the raw map's functional map at this size...
  int zoomout_k_end = 120;   // ...to this one (0: no refinement, the raw map is the answer)
  // 30 -> 120 in steps of 15 on 1500 samples: on FAUST_r as accurate as steps of 3 on 1000 samples (1.89 against
  // 1.96 on 40 pairs) in half the time (docs/results.md, "Stage 1": the ZoomOut sweep).
  int zoomout_step = 15;
  int zoomout_samples = 1500;  // farthest-point samples per shape (mass-weighted); 0: exact ZoomOut
  // Compute the raw (unrefined) point map even when refinement follows (evaluation reports its error). false, with
  // init kFunctionalMap: ZoomOut starts from the learned C's leading block directly, which saves a full-resolution
  // nearest-neighbour search (what Match serves).
  bool raw_map = true;
  // Match(mesh, ops, mesh, ops) prepares the two sides on two threads.
  bool parallel_sides = true;
  NearestNeighborOptions nearest_neighbors;
  CancelCheck cancel;
};
absl::Status CheckLearnedMatchOptions(const LearnedMatchOptions& options);

// How well the final map agrees with the learned features, on the functional map C (k square) it induces; lower is
// better, 0 for a map that carries the features' coefficients exactly and is orthogonal.
struct LearnedMatchQuality {
  double feature_residual = 0;     // ||C A_s - A_t||^2 / ||A_t||^2 (A: the features' spectral coefficients)
  double orthogonality_error = 0;  // ||C^T C - I||_F / sqrt(k)
  double score() const { return feature_residual + orthogonality_error; }
};

struct LearnedMatch {
  std::vector<int> target_to_source;      // #V_t, after refinement
  std::vector<int> raw_target_to_source;  // before refinement (empty when options.raw_map is false and not needed)
  Eigen::MatrixXd C_source_to_target;     // the final functional map (zoomout_k_end square; k without refinement)
  LearnedMatchQuality quality;
  struct Seconds {
    double features = 0, raw = 0, zoomout = 0;
  } seconds;
};

// What matching needs of one shape that does not depend on the other: its features, their spectral coefficients
// and its ZoomOut samples. A server prepares each template's side once per model version.
struct LearnedMatchSide {
  int64_t num_vertices = 0;
  Eigen::MatrixXf features;       // #V by d, rows L2-normalised
  Eigen::MatrixXd coefficients;   // k by d: Phi_k^T M F (of the unnormalised features)
  std::vector<int> samples;       // ZoomOut samples; empty for exact ZoomOut
  Eigen::VectorXd sample_weights;  // their Voronoi masses
  int zoomout_samples = 0;        // the option it was prepared under
};

class LearnedMatcher {
 public:
  // InvalidArgument for a bad config.
  static absl::StatusOr<std::shared_ptr<LearnedMatcher>> Create(const MatcherConfig& config);
  // From the stored config keys (a JSON object's text) and weights (core/nn/parameter_io.h). InvalidArgument naming
  // the key for a bad config; the weights' errors (DataLoss, InvalidArgument naming the tensor) otherwise.
  static absl::StatusOr<std::shared_ptr<LearnedMatcher>> Load(std::string_view config_json, std::string_view weights);

  const MatcherConfig& config() const { return config_; }
  std::string SerializeWeights() const;
  std::string ConfigJson() const;  // the keys Load reads (a JSON object)

  // The operators a shape needs for matching: max(k_eig, k, zoomout_k_end) eigenpairs and gradients.
  MeshOperatorOptions OperatorOptions(const LearnedMatchOptions& options = {}, int threads = 1) const;

  // Both for an area-normalised mesh and its operators (OperatorOptions). InvalidArgument for operators with too
  // few eigenpairs or no gradients, or a mesh that does not match them.
  absl::StatusOr<LearnedMatchSide> PrepareSide(const TriMesh& mesh, const MeshOperators& ops,
                                               const LearnedMatchOptions& options = {}) const;
  absl::StatusOr<LearnedMatch> Match(const LearnedMatchSide& source, const MeshOperators& source_ops,
                                     const LearnedMatchSide& target, const MeshOperators& target_ops,
                                     const LearnedMatchOptions& options = {}) const;
  // PrepareSide for both, then Match.
  absl::StatusOr<LearnedMatch> Match(const TriMesh& source, const MeshOperators& source_ops, const TriMesh& target,
                                     const MeshOperators& target_ops, const LearnedMatchOptions& options = {}) const;

 private:
  explicit LearnedMatcher(const MatcherConfig& config);
  absl::StatusOr<LearnedMatchSide> PrepareSideUnguarded(const TriMesh& mesh, const MeshOperators& ops,
                                                        const LearnedMatchOptions& options) const;
  friend struct LearnedMatcherAccess;  // core/model/learned_matcher_internal.h: the trainer's way to the network
  struct Impl;
  MatcherConfig config_;
  std::shared_ptr<Impl> impl_;
};

}  // namespace meshae
