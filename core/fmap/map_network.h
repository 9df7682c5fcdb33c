// The functional map network of a collection (docs/design.md section 4): which shapes are linked, and the functional
// map C_ij (k1 by k1, a_j = C_ij a_i) on every directed edge i -> j. The CLB/CCLB (core/fmap/latent_basis.h) is
// computed from it.
//
// Graph rule: per category, a closed ring over the category's non-template shapes (in index order) plus a star
// from the category's template to each of them; plus an edge between every pair of category templates. Every
// undirected edge appears in both directions, each with weight 1. The template is left out of the ring because
// the star already links it to every shape; putting it in the ring would only duplicate two star edges.
#pragma once

#include <functional>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace meshae {

// A directed edge i -> j: C_ij maps coefficients on `source` (i) to coefficients on `target` (j); its p2p map is
// the pull-back target_to_source (T_ji, length #V_j).
struct MapNetworkEdge {
  int source = 0;
  int target = 0;
  bool operator==(const MapNetworkEdge& o) const { return source == o.source && target == o.target; }
};

// `shape_categories[s]`: category id of shape s, in [0, #categories). `category_templates[c]`: the shape that is
// category c's template (it must belong to c). Returns the directed edges sorted by (source, target), without
// duplicates or self-loops. A ring of two shapes is one undirected edge; a ring of one or zero shapes has none,
// so a category of a single shape contributes only its template links. InvalidArgument for a category id out of
// range, a category without shapes, or a template that is not in its category.
absl::StatusOr<std::vector<MapNetworkEdge>> BuildMapNetworkEdges(const std::vector<int>& shape_categories,
                                                                 const std::vector<int>& category_templates);

// What the network needs of each shape: its eigenbasis and lumped mass. Not owned; must outlive the call.
struct MapNetworkShape {
  const Eigen::MatrixXd* basis = nullptr;  // #V by >= k, M-orthonormal
  const Eigen::VectorXd* mass = nullptr;   // #V
};

// Supplies the pull-back of an edge: target_to_source (length #V of edge.target). Ground-truth maps, axiomatic
// matching or a cache sit behind it.
using PointMapProvider = std::function<absl::StatusOr<std::vector<int>>(const MapNetworkEdge& edge)>;

class MapNetwork {
 public:
  // C_ij = Phi_j[:, :k]^T M_j Phi_i[T_ji, :k] for every edge. InvalidArgument for an edge naming a shape outside
  // [0, #shapes), a self-loop or a repeated edge, a shape with a missing basis or a basis narrower than k, and
  // for maps that fail FunctionalMapFromPointMap's checks (the message names the edge). Errors of `maps` are
  // passed through with the edge prepended.
  static absl::StatusOr<MapNetwork> FromPointMaps(const std::vector<MapNetworkShape>& shapes,
                                                  std::vector<MapNetworkEdge> edges, int k,
                                                  const PointMapProvider& maps);

  // Precomputed maps, one k by k matrix per edge (same order). Same edge checks; InvalidArgument for a map of
  // the wrong size or with non-finite entries.
  static absl::StatusOr<MapNetwork> FromFunctionalMaps(int num_shapes, std::vector<MapNetworkEdge> edges,
                                                       std::vector<Eigen::MatrixXd> maps, int k);

  int num_shapes() const { return num_shapes_; }
  int k() const { return k_; }
  const std::vector<MapNetworkEdge>& edges() const { return edges_; }
  // C_ij of edges()[e] (k by k).
  const Eigen::MatrixXd& map(int e) const { return maps_[e]; }
  // Index into edges() of source -> target; NotFound naming both shapes when the edge is not in the network.
  absl::StatusOr<int> FindEdge(int source, int target) const;
  // OK when every shape can reach every other over the (undirected) edges; otherwise FailedPrecondition naming
  // a shape that shape 0 cannot reach. A disconnected network has no single latent basis: each component could
  // be rotated independently.
  absl::Status CheckConnected() const;

 private:
  MapNetwork() = default;
  static absl::Status CheckEdges(int num_shapes, const std::vector<MapNetworkEdge>& edges);

  int num_shapes_ = 0;
  int k_ = 0;
  std::vector<MapNetworkEdge> edges_;
  std::vector<Eigen::MatrixXd> maps_;
};

}  // namespace meshae
