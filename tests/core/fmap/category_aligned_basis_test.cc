// SolveCategoryAlignedLatentBasis: per-category CLBs aligned through the links between categories.
#include <numeric>
#include <random>

#include <Eigen/QR>
#include <gtest/gtest.h>

#include "core/fmap/latent_basis.h"
#include "core/fmap/map_network.h"
#include "fmap_test_shapes.h"

namespace meshae {
namespace {

constexpr int kEig = 16;
constexpr int kK1 = 10;
constexpr int kK2 = 8;

// Three tessellations of one worm pose; category A uses their eigenbases as computed, category B the same
// meshes with every basis rotated by one random orthogonal Q (still M-orthonormal), so B's CLB differs from A's
// by Q and the alignment has real work to do.
class CategoryAlignedBasisTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    shapes_ = new std::vector<SpectralTestShape>();
    for (int i = 0; i < 3; ++i) {
      shapes_->push_back(MakeSpectralTestShape(RandomPose(ShapeCategory::kWorm, 3), 700 + 120 * i, 40 + i, kEig));
    }
    std::mt19937 rng(7);
    std::normal_distribution<double> normal;
    Eigen::MatrixXd G(kK1, kK1);
    for (int i = 0; i < G.size(); ++i) G.data()[i] = normal(rng);
    Eigen::HouseholderQR<Eigen::MatrixXd> qr(G);
    Q_ = new Eigen::MatrixXd(qr.householderQ() * Eigen::MatrixXd::Identity(kK1, kK1));
    rotated_ = new std::vector<Eigen::MatrixXd>();
    for (const SpectralTestShape& s : *shapes_) rotated_->push_back(s.ops.evecs.leftCols(kK1) * *Q_);
  }
  static void TearDownTestSuite() {
    delete shapes_;
    delete Q_;
    delete rotated_;
  }

  // Nodes 0-2: category A (template 0); nodes 3-5: category B, the same meshes (template 3).
  static int Mesh(int node) { return node % 3; }
  static std::vector<int> Categories() { return {0, 0, 0, 1, 1, 1}; }

  // `garbage_links`: the template links get a random vertex map instead of the true one.
  static MapNetwork Network(bool garbage_links) {
    std::vector<MapNetworkShape> views;
    for (int node = 0; node < 6; ++node) {
      const SpectralTestShape& s = (*shapes_)[Mesh(node)];
      views.push_back({node < 3 ? &s.ops.evecs : &(*rotated_)[Mesh(node)], &s.ops.mass});
    }
    const std::vector<MapNetworkEdge> edges = BuildMapNetworkEdges(Categories(), {0, 3}).value();
    const PointMapProvider maps = [&](const MapNetworkEdge& e) -> absl::StatusOr<std::vector<int>> {
      const SyntheticShape& source = (*shapes_)[Mesh(e.source)].shape;
      const SyntheticShape& target = (*shapes_)[Mesh(e.target)].shape;
      const bool link = (e.source < 3) != (e.target < 3);
      if (link && garbage_links) {
        std::mt19937 rng(e.source * 10 + e.target);
        std::uniform_int_distribution<int> pick(0, static_cast<int>(source.mesh.num_vertices()) - 1);
        std::vector<int> map(target.mesh.num_vertices());
        for (int& v : map) v = pick(rng);
        return map;
      }
      if (Mesh(e.source) == Mesh(e.target)) {
        std::vector<int> id(target.mesh.num_vertices());
        std::iota(id.begin(), id.end(), 0);
        return id;
      }
      absl::StatusOr<GroundTruthMap> gt = GroundTruthCorrespondence(source, target);
      if (!gt.ok()) return gt.status();
      return gt->target_to_source;
    };
    return MapNetwork::FromPointMaps(views, edges, kK1, maps).value();
  }

  static LatentBasisOptions Options() {
    LatentBasisOptions options;
    options.k1 = kK1;
    options.k2 = kK2;
    return options;
  }

  // Stacked first k2 columns of the nodes [first, first + 3).
  static Eigen::MatrixXd Stacked(const ConsistentLatentBasis& clb, int first) {
    Eigen::MatrixXd out(3 * kK1, kK2);
    for (int i = 0; i < 3; ++i) out.middleRows(i * kK1, kK1) = clb.Y[first + i].leftCols(kK2);
    return out;
  }

  static std::vector<SpectralTestShape>* shapes_;
  static Eigen::MatrixXd* Q_;
  static std::vector<Eigen::MatrixXd>* rotated_;
};
std::vector<SpectralTestShape>* CategoryAlignedBasisTest::shapes_ = nullptr;
Eigen::MatrixXd* CategoryAlignedBasisTest::Q_ = nullptr;
std::vector<Eigen::MatrixXd>* CategoryAlignedBasisTest::rotated_ = nullptr;

double ConstraintError(const ConsistentLatentBasis& clb) {
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(kK1, kK1);
  for (const Eigen::MatrixXd& Y : clb.Y) gram += Y.transpose() * Y;
  return (gram - static_cast<double>(clb.Y.size()) * Eigen::MatrixXd::Identity(kK1, kK1)).cwiseAbs().maxCoeff();
}

TEST_F(CategoryAlignedBasisTest, OneCategoryIsTheJointSolve) {
  const MapNetwork net = Network(false);
  const ConsistentLatentBasis joint = SolveConsistentLatentBasis(net, Options()).value();
  const ConsistentLatentBasis aligned =
      SolveCategoryAlignedLatentBasis(net, std::vector<int>(6, 0), Options()).value();
  for (int i = 0; i < 6; ++i) EXPECT_TRUE(aligned.Y[i].isApprox(joint.Y[i], 1e-12)) << i;
}

TEST_F(CategoryAlignedBasisTest, GoodLinksAlignTheCategories) {
  const MapNetwork net = Network(false);
  const ConsistentLatentBasis clb = SolveCategoryAlignedLatentBasis(net, Categories(), Options()).value();
  EXPECT_LT(ConstraintError(clb), 1e-9 * 6);
  // Node 3 + i is node i's mesh in a basis rotated by Q: the link map is Q^T, so aligned latent bases satisfy
  // Y_(3+i) = Q^T Y_i on the first k2 columns. Before alignment they differ by a k2 rotation at least (Q mixes
  // all k1 columns, and the per-category solves fix their own signs).
  for (int i = 0; i < 3; ++i) {
    const Eigen::MatrixXd expected = Q_->transpose() * clb.Y[i].leftCols(kK2);
    EXPECT_LT((clb.Y[3 + i].leftCols(kK2) - expected).norm() / expected.norm(), 1e-6) << i;
  }
}

TEST_F(CategoryAlignedBasisTest, GarbageLinksLeaveEachCategorysSpanAlone) {
  const MapNetwork net = Network(true);
  const ConsistentLatentBasis clb = SolveCategoryAlignedLatentBasis(net, Categories(), Options()).value();
  EXPECT_LT(ConstraintError(clb), 1e-9 * 6);
  // The span of each category's first k2 columns is that of the category's CLB solved alone: the links decide
  // only how the categories' coordinates are rotated against each other.
  for (int first : {0, 3}) {
    std::vector<MapNetworkEdge> edges;
    std::vector<Eigen::MatrixXd> maps;
    for (size_t e = 0; e < net.edges().size(); ++e) {
      const MapNetworkEdge& edge = net.edges()[e];
      if (edge.source >= first && edge.source < first + 3 && edge.target >= first && edge.target < first + 3) {
        edges.push_back({edge.source - first, edge.target - first});
        maps.push_back(net.map(static_cast<int>(e)));
      }
    }
    const MapNetwork alone_net = MapNetwork::FromFunctionalMaps(3, edges, maps, kK1).value();
    const ConsistentLatentBasis alone = SolveConsistentLatentBasis(alone_net, Options()).value();
    const Eigen::MatrixXd A = Stacked(alone, 0), B = Stacked(clb, first);
    // A^T A = 3 I, so A A^T / 3 projects onto span(A).
    const Eigen::MatrixXd residual = B - A * (A.transpose() * B) / 3.0;
    EXPECT_LT(residual.norm() / B.norm(), 1e-8) << "category starting at node " << first;
  }
}

TEST_F(CategoryAlignedBasisTest, BadCategoryLists) {
  const MapNetwork net = Network(false);
  EXPECT_EQ(SolveCategoryAlignedLatentBasis(net, {0, 0, 1}, Options()).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SolveCategoryAlignedLatentBasis(net, {0, 0, 0, -1, 1, 1}, Options()).status().code(),
            absl::StatusCode::kInvalidArgument);
  // Category 1 missing (ids 0 and 2 only).
  EXPECT_EQ(SolveCategoryAlignedLatentBasis(net, {0, 0, 0, 2, 2, 2}, Options()).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace meshae
