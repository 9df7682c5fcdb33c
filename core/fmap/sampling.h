// Farthest point sampling of mesh vertices: the well-spread subsets on which accelerated ZoomOut (zoomout.h)
// runs its iterations (Melzi et al. 2019 use Euclidean farthest point samples for the same purpose).
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/mesh/tri_mesh.h"

namespace meshae {

// `count` distinct vertex ids, greedily each the vertex farthest (Euclidean) from those chosen so far, starting
// from vertex `first`. Deterministic. InvalidArgument unless 1 <= count <= #V and first is a vertex.
absl::StatusOr<std::vector<int>> FarthestPointSampling(const VertexMatrix& V, int count, int first = 0);

// The samples and the total of `mass` (#V) over each sample's Euclidean Voronoi cell (the vertices nearer to it
// than to any other sample): the weights that make a least-squares fit on the samples approximate the surface
// L2 fit, as ZoomOutSamples::target_weights.
struct WeightedSamples {
  std::vector<int> vertices;
  Eigen::VectorXd weights;
};
absl::StatusOr<WeightedSamples> FarthestPointSamplingWithWeights(const VertexMatrix& V, const Eigen::VectorXd& mass,
                                                                 int count, int first = 0);

}  // namespace meshae
