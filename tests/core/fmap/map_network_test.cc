#include "core/fmap/map_network.h"

#include <algorithm>
#include <numeric>
#include <set>
#include <utility>

#include <gtest/gtest.h>

#include "absl/status/status.h"

namespace meshae {
namespace {

std::set<std::pair<int, int>> Undirected(const std::vector<MapNetworkEdge>& edges) {
  std::set<std::pair<int, int>> out;
  for (const MapNetworkEdge& e : edges) out.emplace(std::min(e.source, e.target), std::max(e.source, e.target));
  return out;
}

void ExpectSymmetricSimple(const std::vector<MapNetworkEdge>& edges) {
  std::set<std::pair<int, int>> directed;
  for (const MapNetworkEdge& e : edges) {
    EXPECT_NE(e.source, e.target);
    EXPECT_TRUE(directed.emplace(e.source, e.target).second) << e.source << " -> " << e.target << " twice";
  }
  for (const MapNetworkEdge& e : edges) EXPECT_TRUE(directed.count({e.target, e.source})) << "missing reverse";
}

TEST(MapNetworkEdgesTest, TwoCategoriesRingStarAndTemplateLink) {
  // Category 0: template 0, ring over 1..4 (4 edges) + star (4). Category 1: template 5, ring over {6, 7} is a
  // single edge + star (2). One template link 0 - 5. 12 undirected edges, 24 directed.
  const std::vector<MapNetworkEdge> edges = BuildMapNetworkEdges({0, 0, 0, 0, 0, 1, 1, 1}, {0, 5}).value();
  ExpectSymmetricSimple(edges);
  EXPECT_EQ(edges.size(), 24u);
  const std::set<std::pair<int, int>> expected = {{1, 2}, {2, 3}, {3, 4}, {1, 4}, {0, 1}, {0, 2},
                                                  {0, 3}, {0, 4}, {6, 7}, {5, 6}, {5, 7}, {0, 5}};
  EXPECT_EQ(Undirected(edges), expected);
  EXPECT_TRUE(std::is_sorted(edges.begin(), edges.end(), [](const MapNetworkEdge& a, const MapNetworkEdge& b) {
    return std::make_pair(a.source, a.target) < std::make_pair(b.source, b.target);
  }));
}

TEST(MapNetworkEdgesTest, SingleShapeCategoryAndTemplateNotFirst) {
  // Category 0 is its template alone; category 1 has template 3 and ring {1, 2}; three categories' templates are
  // linked pairwise.
  const std::vector<MapNetworkEdge> edges = BuildMapNetworkEdges({0, 1, 1, 1, 2}, {0, 3, 4}).value();
  ExpectSymmetricSimple(edges);
  const std::set<std::pair<int, int>> expected = {{1, 2}, {1, 3}, {2, 3}, {0, 3}, {0, 4}, {3, 4}};
  EXPECT_EQ(Undirected(edges), expected);
  EXPECT_EQ(edges.size(), 2 * expected.size());
}

TEST(MapNetworkEdgesTest, EightyShapeRing) {
  const std::vector<MapNetworkEdge> edges = BuildMapNetworkEdges(std::vector<int>(80, 0), {0}).value();
  ExpectSymmetricSimple(edges);
  EXPECT_EQ(edges.size(), 2u * (79 + 79));  // ring over the 79 non-templates + star
}

TEST(MapNetworkEdgesTest, BadGraphDescriptions) {
  const auto kInvalid = absl::StatusCode::kInvalidArgument;
  EXPECT_EQ(BuildMapNetworkEdges({0, 2}, {0, 1}).status().code(), kInvalid);  // category out of range
  EXPECT_EQ(BuildMapNetworkEdges({0, 0}, {0, 1}).status().code(), kInvalid);  // empty category 1
  EXPECT_EQ(BuildMapNetworkEdges({0, 1}, {1, 0}).status().code(), kInvalid);  // template in the wrong category
  EXPECT_EQ(BuildMapNetworkEdges({0, 1}, {0, 7}).status().code(), kInvalid);  // template out of range
}

TEST(MapNetworkTest, FunctionalMapChecksAndLookup) {
  const auto kInvalid = absl::StatusCode::kInvalidArgument;
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(3, 3);
  EXPECT_EQ(MapNetwork::FromFunctionalMaps(2, {{0, 1}, {0, 1}}, {I, I}, 3).status().code(), kInvalid);
  EXPECT_EQ(MapNetwork::FromFunctionalMaps(2, {{1, 1}}, {I}, 3).status().code(), kInvalid);
  EXPECT_EQ(MapNetwork::FromFunctionalMaps(2, {{0, 2}}, {I}, 3).status().code(), kInvalid);
  EXPECT_EQ(MapNetwork::FromFunctionalMaps(2, {{0, 1}}, {Eigen::MatrixXd::Identity(3, 2)}, 3).status().code(),
            kInvalid);
  EXPECT_EQ(MapNetwork::FromFunctionalMaps(2, {{0, 1}, {1, 0}}, {I}, 3).status().code(), kInvalid);

  const MapNetwork net = MapNetwork::FromFunctionalMaps(3, {{0, 1}, {1, 0}}, {I, 2 * I}, 3).value();
  EXPECT_EQ(net.FindEdge(1, 0).value(), 1);
  EXPECT_EQ(net.map(1)(0, 0), 2.0);
  EXPECT_EQ(net.FindEdge(0, 2).status().code(), absl::StatusCode::kNotFound);
  const absl::Status connected = net.CheckConnected();
  EXPECT_EQ(connected.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(connected.message().find("shape 2"), std::string::npos) << connected;
}

TEST(MapNetworkTest, PointMapsBecomeFunctionalMaps) {
  // Two copies of a 4-vertex "shape" with the standard basis scaled to unit mass: the identity pull-back gives
  // C = I, a swap of two vertices a permutation matrix.
  const Eigen::VectorXd mass = Eigen::VectorXd::Constant(4, 0.25);
  const Eigen::MatrixXd basis = 2.0 * Eigen::MatrixXd::Identity(4, 4);
  std::vector<MapNetworkShape> shapes(2, MapNetworkShape{&basis, &mass});
  const PointMapProvider maps = [](const MapNetworkEdge& e) -> absl::StatusOr<std::vector<int>> {
    if (e.source == 0) return std::vector<int>{1, 0, 2, 3};
    return std::vector<int>{0, 1, 2, 3};
  };
  const MapNetwork net = MapNetwork::FromPointMaps(shapes, {{0, 1}, {1, 0}}, 3, maps).value();
  EXPECT_LT((net.map(1) - Eigen::MatrixXd::Identity(3, 3)).norm(), 1e-14);
  Eigen::MatrixXd swap = Eigen::MatrixXd::Zero(3, 3);
  swap(0, 1) = swap(1, 0) = swap(2, 2) = 1;
  EXPECT_LT((net.map(0) - swap).norm(), 1e-14);

  // Errors name the edge.
  const PointMapProvider failing = [](const MapNetworkEdge&) -> absl::StatusOr<std::vector<int>> {
    return absl::NotFoundError("no map on disk");
  };
  const absl::Status s = MapNetwork::FromPointMaps(shapes, {{0, 1}}, 3, failing).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kNotFound);
  EXPECT_NE(s.message().find("edge 0 -> 1"), std::string::npos) << s;
  EXPECT_EQ(MapNetwork::FromPointMaps(shapes, {{0, 1}}, 5, maps).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace meshae
