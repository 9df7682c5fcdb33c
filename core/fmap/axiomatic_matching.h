// Matching two meshes with no model (DESIGN.md section 3): WKS descriptors -> functional map -> ZoomOut.
// Plain WKS is intrinsic, so it cannot tell a shape from its mirror image: on humans it confuses left and right.
// An orientation-aware term (orientation_weight > 0) resolves that; see the implementation for the method and
// docs/benchmarks.md for its measured effect.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/fmap/functional_map.h"
#include "core/fmap/zoomout.h"
#include "core/mesh/tri_mesh.h"
#include "core/spectral/descriptors.h"
#include "core/spectral/mesh_operators.h"

namespace meshae {

struct AxiomaticMatchOptions {
  int k_descriptor_fit = 30;   // size of the initial functional map (ZoomOut's k_start)
  WksOptions wks;
  FunctionalMapSolveOptions solve;
  double orientation_weight = 0;  // 0: plain WKS fit; > 0: with the orientation-aware term
  // Descriptors (evenly spaced WKS columns) that get an orientation operator each (core/fmap/orientation.h).
  // The weight is relative: the term's weight is orientation_weight * ||A||^2 / (mean over the two shapes of
  // sum_i ||O_i||^2), A the source descriptor coefficients, so it does not depend on descriptor or mesh scale.
  int orientation_descriptors = 25;
  ZoomOutOptions zoomout;         // k_start is overridden by k_descriptor_fit
  int zoomout_samples = 0;        // > 0: sampled ZoomOut with this many farthest points per shape; 0: exact
};

struct AxiomaticMatchTimings {
  double fmap = 0;     // descriptors + functional-map fit
  double zoomout = 0;  // refinement + final p2p
};

struct AxiomaticMatch {
  std::vector<int> target_to_source;   // #V_target: the source vertex of each target vertex
  Eigen::MatrixXd C_source_to_target;  // k_end by k_end
  Eigen::MatrixXd C_initial_source_to_target;  // the descriptor fit, k_descriptor_fit square
  AxiomaticMatchTimings seconds;
};

// Orientation-aware fit (orientation_weight > 0): Ren et al. 2018's orientation-preserving operators
// O_i = Phi^+ <n x grad f_i, grad .> Phi for WKS columns f_i on each shape, and
//   ||C A - B||^2 + mu Laplacian term + w sum_i ||C O_i^source - O_i^target C||^2
// solved jointly for all entries of C (SolveFunctionalMapWithOperators). A mirror image flips the sign of
// O_i, which is what lets the fit tell a shape from its reflection. The per-face normals come from the meshes'
// counter-clockwise winding (outward for the FAUST and synthetic meshes), not from the operators' frames.
// The recommended orientation_weight, measured on FAUST_r (table in axiomatic_matching.cc): from 0.02 to 0.1 the
// term fixes the left-right flips of plain WKS; at 0.2 and above it starts to outweigh the descriptors and
// makes its own mistakes.
inline constexpr double kRecommendedOrientationWeight = 0.05;

// Both meshes area-normalised, with operators of at least zoomout.k_end eigenpairs (frames/normals are needed
// when orientation_weight > 0). InvalidArgument naming the problem for inconsistent inputs.
absl::StatusOr<AxiomaticMatch> MatchAxiomatic(const TriMesh& source, const MeshOperators& source_ops,
                                              const TriMesh& target, const MeshOperators& target_ops,
                                              const AxiomaticMatchOptions& options = {});

}  // namespace meshae
