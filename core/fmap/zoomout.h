// ZoomOut (Melzi et al. 2019, docs/design.md section 3): spectral upsampling of a functional map. From C at size
// k_start, repeat: p2p from C at the current size, then C from that p2p at size + step; finish with a p2p at
// k_end. Paper defaults: 30 -> 120 in 30 steps of 3.
//
// Cost: one nearest-neighbour search per iteration (#V_t queries among #V_s points in k dimensions), dominating
// everything else. No index is reused: the points Phi_s[:, :k] C^T and the queries Phi_t[:, :k] both change every
// iteration, so a brute-force GEMM (core/fmap/nearest_neighbors.h) is as good as any index here.
//
// Measured on FAUST_r tr_reg_000 -> tr_reg_001 (NormalizeArea, ComputeMeshOperators k_eig 128; WKS fmap at k = 30,
// mu 1e-3, plain mask; 30 -> 120 step 3; eigensolve not counted; harness tests/core/fmap/fmap_benchmark_test.cc
// DISABLED_ZoomOutFaust), exact and with 300 to 2000 farthest-point samples per shape: times and errors in
// docs/benchmarks.md, "Matching". Exact ZoomOut spends nearly all its time in its 31 nearest-neighbour searches of
// 5000 x 5000 in 30..120 dimensions; the sampled mode is the only way to the 0.5 s per pair target here, and from
// 1000 samples on it is as accurate as the exact mode; its final full-resolution p2p at k = 120 is most of what
// remains. Voronoi-mass weights (target_weights) measured no better than none with FPS samples.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/common/cancel_check.h"
#include "core/fmap/nearest_neighbors.h"

namespace meshae {

struct ZoomOutOptions {
  int k_start = 30;
  int k_end = 120;
  int step = 3;
  NearestNeighborOptions nearest_neighbors;
  CancelCheck cancel;  // consulted before every iteration; its status ends the refinement
};

// Acceleration (Melzi et al. 2019, section on efficiency): run the iterations on vertex subsets only, e.g.
// FarthestPointSampling (sampling.h) of ~1000 vertices per shape. Each iteration then matches target samples
// among source samples, and C at the next size is the least-squares fit Phi_t[St, :k] C = Phi_s[T(St), :k]
// (no mass matrix on a subset); only the final p2p runs on all vertices. Empty = all vertices (exact ZoomOut).
// The target subset needs at least k_end vertices for the least-squares fit to be determined.
struct ZoomOutSamples {
  std::vector<int> source;
  std::vector<int> target;
  // Optional, one positive weight per target sample (e.g. its Voronoi area, FarthestPointSamplingWithWeights):
  // a weighted fit, which with every vertex and the mass as weights is exactly the full ZoomOut step.
  Eigen::VectorXd target_weights;
};

struct ZoomOutResult {
  std::vector<int> target_to_source;  // #V_t, the final p2p map at k_end
  Eigen::MatrixXd C_source_to_target;  // k_end by k_end, the map the final p2p was computed from
  int iterations = 0;                  // upsampling steps (30 with the defaults)
  double nearest_neighbor_seconds = 0;
  double seconds = 0;
};

// `C_source_to_target_initial` must be k_start by k_start. Bases: #V by >= k_end, M-orthonormal; `target_mass`
// #V_t. InvalidArgument for inconsistent options or sizes.
absl::StatusOr<ZoomOutResult> ZoomOut(const Eigen::MatrixXd& C_source_to_target_initial,
                                      const Eigen::MatrixXd& source_basis, const Eigen::MatrixXd& target_basis,
                                      const Eigen::VectorXd& target_mass, const ZoomOutOptions& options = {},
                                      const ZoomOutSamples& samples = {});

// Starts from a p2p map instead: C at k_start from `target_to_source`, then ZoomOut.
absl::StatusOr<ZoomOutResult> ZoomOutFromPointMap(const std::vector<int>& target_to_source,
                                                  const Eigen::MatrixXd& source_basis,
                                                  const Eigen::MatrixXd& target_basis,
                                                  const Eigen::VectorXd& target_mass,
                                                  const ZoomOutOptions& options = {},
                                                  const ZoomOutSamples& samples = {});

}  // namespace meshae
