#include "core/fmap/map_network.h"

#include <algorithm>
#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/fmap/map_conversion.h"

namespace meshae {
namespace {

// Adds both directions of the undirected edge {a, b}; the set removes the duplicates a ring of two shapes or a
// template-template link would otherwise create.
void AddBoth(int a, int b, std::set<std::pair<int, int>>& edges) {
  if (a == b) return;
  edges.emplace(a, b);
  edges.emplace(b, a);
}

}  // namespace

absl::StatusOr<std::vector<MapNetworkEdge>> BuildMapNetworkEdges(const std::vector<int>& shape_categories,
                                                                 const std::vector<int>& category_templates) {
  const int num_categories = static_cast<int>(category_templates.size());
  const int num_shapes = static_cast<int>(shape_categories.size());
  std::vector<std::vector<int>> members(num_categories);
  for (int s = 0; s < num_shapes; ++s) {
    const int c = shape_categories[s];
    if (c < 0 || c >= num_categories) {
      return absl::InvalidArgumentError(
          absl::StrCat("shape ", s, " has category ", c, ", outside [0, ", num_categories, ")"));
    }
    members[c].push_back(s);
  }
  std::set<std::pair<int, int>> edges;
  for (int c = 0; c < num_categories; ++c) {
    const int t = category_templates[c];
    if (members[c].empty()) return absl::InvalidArgumentError(absl::StrCat("category ", c, " has no shapes"));
    if (t < 0 || t >= num_shapes || shape_categories[t] != c) {
      return absl::InvalidArgumentError(absl::StrCat("template ", t, " of category ", c, " is not a shape of it"));
    }
    std::vector<int> ring;
    for (int s : members[c]) {
      if (s != t) ring.push_back(s);
    }
    const int r = static_cast<int>(ring.size());
    // i <-> i+1, closed. For r == 2 the closing edge equals the first one and the set drops it.
    if (r >= 2) {
      for (int i = 0; i < r; ++i) AddBoth(ring[i], ring[(i + 1) % r], edges);
    }
    for (int s : ring) AddBoth(t, s, edges);
  }
  for (int a = 0; a < num_categories; ++a) {
    for (int b = a + 1; b < num_categories; ++b) AddBoth(category_templates[a], category_templates[b], edges);
  }
  std::vector<MapNetworkEdge> out;
  out.reserve(edges.size());
  for (const auto& [i, j] : edges) out.push_back({i, j});
  return out;
}

absl::Status MapNetwork::CheckEdges(int num_shapes, const std::vector<MapNetworkEdge>& edges) {
  if (num_shapes < 1) return absl::InvalidArgumentError("a map network needs at least one shape");
  std::set<std::pair<int, int>> seen;
  for (size_t e = 0; e < edges.size(); ++e) {
    const MapNetworkEdge& edge = edges[e];
    if (edge.source < 0 || edge.source >= num_shapes || edge.target < 0 || edge.target >= num_shapes) {
      return absl::InvalidArgumentError(absl::StrCat("edge ", e, " (", edge.source, " -> ", edge.target,
                                                     ") names a shape outside [0, ", num_shapes, ")"));
    }
    if (edge.source == edge.target) {
      return absl::InvalidArgumentError(absl::StrCat("edge ", e, " is a self-loop on shape ", edge.source));
    }
    if (!seen.emplace(edge.source, edge.target).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("edge ", edge.source, " -> ", edge.target, " appears more than once"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<MapNetwork> MapNetwork::FromPointMaps(const std::vector<MapNetworkShape>& shapes,
                                                     std::vector<MapNetworkEdge> edges, int k,
                                                     const PointMapProvider& maps) {
  const int n = static_cast<int>(shapes.size());
  if (absl::Status s = CheckEdges(n, edges); !s.ok()) return s;
  if (k < 1) return absl::InvalidArgumentError(absl::StrCat("k must be positive, got ", k));
  for (int s = 0; s < n; ++s) {
    if (shapes[s].basis == nullptr || shapes[s].mass == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat("shape ", s, " has no basis or mass"));
    }
    if (shapes[s].basis->cols() < k) {
      return absl::InvalidArgumentError(
          absl::StrCat("shape ", s, " has ", shapes[s].basis->cols(), " basis vectors, fewer than k = ", k));
    }
  }
  MapNetwork net;
  net.num_shapes_ = n;
  net.k_ = k;
  net.maps_.reserve(edges.size());
  for (const MapNetworkEdge& edge : edges) {
    const std::string name = absl::StrCat("edge ", edge.source, " -> ", edge.target, ": ");
    absl::StatusOr<std::vector<int>> target_to_source = maps(edge);
    if (!target_to_source.ok()) {
      return absl::Status(target_to_source.status().code(),
                          absl::StrCat(name, target_to_source.status().message()));
    }
    const MapNetworkShape& src = shapes[edge.source];
    const MapNetworkShape& tgt = shapes[edge.target];
    absl::StatusOr<Eigen::MatrixXd> C =
        FunctionalMapFromPointMap(*target_to_source, *src.basis, *tgt.basis, *tgt.mass, k, k);
    if (!C.ok()) return absl::Status(C.status().code(), absl::StrCat(name, C.status().message()));
    net.maps_.push_back(*std::move(C));
  }
  net.edges_ = std::move(edges);
  return net;
}

absl::StatusOr<MapNetwork> MapNetwork::FromFunctionalMaps(int num_shapes, std::vector<MapNetworkEdge> edges,
                                                          std::vector<Eigen::MatrixXd> maps, int k) {
  if (absl::Status s = CheckEdges(num_shapes, edges); !s.ok()) return s;
  if (k < 1) return absl::InvalidArgumentError(absl::StrCat("k must be positive, got ", k));
  if (maps.size() != edges.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(maps.size(), " functional maps for ", edges.size(), " edges"));
  }
  for (size_t e = 0; e < maps.size(); ++e) {
    if (maps[e].rows() != k || maps[e].cols() != k) {
      return absl::InvalidArgumentError(absl::StrCat("map of edge ", edges[e].source, " -> ", edges[e].target,
                                                     " is ", maps[e].rows(), " by ", maps[e].cols(),
                                                     ", expected ", k, " by ", k));
    }
    if (!maps[e].allFinite()) {
      return absl::InvalidArgumentError(
          absl::StrCat("map of edge ", edges[e].source, " -> ", edges[e].target, " has non-finite entries"));
    }
  }
  MapNetwork net;
  net.num_shapes_ = num_shapes;
  net.k_ = k;
  net.edges_ = std::move(edges);
  net.maps_ = std::move(maps);
  return net;
}

absl::StatusOr<int> MapNetwork::FindEdge(int source, int target) const {
  for (size_t e = 0; e < edges_.size(); ++e) {
    if (edges_[e].source == source && edges_[e].target == target) return static_cast<int>(e);
  }
  return absl::NotFoundError(absl::StrCat("no edge ", source, " -> ", target, " in the map network"));
}

absl::Status MapNetwork::CheckConnected() const {
  std::vector<std::vector<int>> adjacency(num_shapes_);
  for (const MapNetworkEdge& e : edges_) {
    adjacency[e.source].push_back(e.target);
    adjacency[e.target].push_back(e.source);
  }
  std::vector<char> reached(num_shapes_, 0);
  std::vector<int> stack = {0};
  reached[0] = 1;
  while (!stack.empty()) {
    const int s = stack.back();
    stack.pop_back();
    for (int t : adjacency[s]) {
      if (!reached[t]) {
        reached[t] = 1;
        stack.push_back(t);
      }
    }
  }
  for (int s = 0; s < num_shapes_; ++s) {
    if (!reached[s]) {
      return absl::FailedPreconditionError(
          absl::StrCat("map network is disconnected: shape ", s, " cannot be reached from shape 0"));
    }
  }
  return absl::OkStatus();
}

}  // namespace meshae
