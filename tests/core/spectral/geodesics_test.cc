#include "core/spectral/geodesics.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/mesh/primitives.h"

namespace meshae {
namespace {

// Great-circle distance on the unit sphere from vertex `source` of an icosphere (its vertices lie on the sphere).
Eigen::VectorXd GreatCircle(const TriMesh& sphere, int source) {
  Eigen::VectorXd d(sphere.num_vertices());
  for (int64_t v = 0; v < sphere.num_vertices(); ++v) {
    d[v] = std::acos(std::clamp(sphere.V.row(v).normalized().dot(sphere.V.row(source).normalized()), -1.0, 1.0));
  }
  return d;
}

struct RelativeErrors {
  double mean = 0, max = 0;
};

// Relative error of `approx` against `exact` over the vertices at least `min_distance` from the source.
RelativeErrors Compare(const Eigen::VectorXd& approx, const Eigen::VectorXd& exact, double min_distance) {
  RelativeErrors e;
  int count = 0;
  for (Eigen::Index v = 0; v < exact.size(); ++v) {
    if (exact[v] < min_distance) continue;
    const double r = std::abs(approx[v] - exact[v]) / exact[v];
    e.mean += r;
    e.max = std::max(e.max, r);
    ++count;
  }
  e.mean /= count;
  return e;
}

TEST(HeatGeodesicTest, MatchesGreatCirclesOnSphere) {
  const TriMesh sphere = MakeIcosphere(4);
  auto solver = HeatGeodesicSolver::Create(sphere);
  ASSERT_TRUE(solver.ok()) << solver.status();
  for (int source : {0, 123, 2000}) {
    auto d = (*solver)->Distances({source});
    ASSERT_TRUE(d.ok()) << d.status();
    EXPECT_EQ((*d)[source], 0.0);
    EXPECT_GE(d->minCoeff(), 0.0);
    const RelativeErrors e = Compare(*d, GreatCircle(sphere, source), 0.3);
    EXPECT_LT(e.mean, 0.03) << "source " << source;
    EXPECT_LT(e.max, 0.08) << "source " << source;
  }
}

TEST(HeatGeodesicTest, MatchesEuclideanDistancesOnGrid) {
  const TriMesh grid = MakeGrid(40, 40);
  const int centre = 20 * 41 + 20;
  auto d = HeatGeodesics(grid, {centre});
  ASSERT_TRUE(d.ok()) << d.status();
  Eigen::VectorXd exact(grid.num_vertices());
  for (int64_t v = 0; v < grid.num_vertices(); ++v) exact[v] = (grid.V.row(v) - grid.V.row(centre)).norm();
  const RelativeErrors e = Compare(*d, exact, 0.15);
  EXPECT_LT(e.mean, 0.03);
  EXPECT_LT(e.max, 0.1);
}

TEST(HeatGeodesicTest, AveragedBoundaryConditionsOnGrid) {
  const TriMesh grid = MakeGrid(40, 40);
  HeatGeodesicOptions averaged;
  averaged.average_boundary_conditions = true;
  const int centre = 20 * 41 + 20;
  auto d = HeatGeodesics(grid, {centre}, averaged);
  ASSERT_TRUE(d.ok()) << d.status();
  Eigen::VectorXd exact(grid.num_vertices());
  for (int64_t v = 0; v < grid.num_vertices(); ++v) exact[v] = (grid.V.row(v) - grid.V.row(centre)).norm();
  EXPECT_LT(Compare(*d, exact, 0.15).mean, 0.03);
  // A lone source on the boundary gets no Dirichlet heat: the field, hence the distance, is the Neumann one.
  auto corner_averaged = HeatGeodesics(grid, {0}, averaged);
  auto corner_neumann = HeatGeodesics(grid, {0});
  ASSERT_TRUE(corner_averaged.ok() && corner_neumann.ok());
  EXPECT_LT((*corner_averaged - *corner_neumann).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(HeatGeodesicTest, MultipleSourcesGiveTheNearest) {
  const TriMesh sphere = MakeIcosphere(4);
  // Antipodal pair: the icosphere is symmetric under v -> -v.
  int antipode = 0;
  (sphere.V * sphere.V.row(0).transpose()).minCoeff(&antipode);
  auto d = HeatGeodesics(sphere, {0, antipode});
  ASSERT_TRUE(d.ok()) << d.status();
  const Eigen::VectorXd exact = GreatCircle(sphere, 0).cwiseMin(GreatCircle(sphere, antipode));
  EXPECT_EQ((*d)[0], 0.0);
  EXPECT_EQ((*d)[antipode], 0.0);
  EXPECT_LT(Compare(*d, exact, 0.3).mean, 0.04);
}

TEST(HeatGeodesicTest, DistancesFromEachMatchesSingleSolves) {
  const TriMesh sphere = MakeIcosphere(3);
  auto solver = HeatGeodesicSolver::Create(sphere);
  ASSERT_TRUE(solver.ok()) << solver.status();
  std::vector<int> sources;
  for (int s = 0; s < 70; ++s) sources.push_back(s * 9);  // more than one batch of columns
  auto all = (*solver)->DistancesFromEach(sources);
  ASSERT_TRUE(all.ok()) << all.status();
  ASSERT_EQ(all->cols(), 70);
  for (int k : {0, 33, 69}) {
    auto one = (*solver)->Distances({sources[k]});
    ASSERT_TRUE(one.ok());
    EXPECT_LT((all->col(k) - *one).cwiseAbs().maxCoeff(), 1e-9) << "column " << k;
  }
}

TEST(HeatGeodesicTest, OtherComponentIsInfinitelyFar) {
  TriMesh second = MakeIcosphere(2);
  second.V.col(0).array() += 5.0;
  const TriMesh two = ConcatenateMeshes(MakeIcosphere(2), second);
  const int64_t n1 = 162;
  for (bool heat : {true, false}) {
    auto d = heat ? HeatGeodesics(two, {3}) : DijkstraGeodesics(two, {3});
    ASSERT_TRUE(d.ok()) << d.status();
    EXPECT_TRUE(d->head(n1).allFinite()) << (heat ? "heat" : "dijkstra");
    EXPECT_LT(d->head(n1).maxCoeff(), 3.5);
    EXPECT_TRUE((d->tail(two.num_vertices() - n1).array() == std::numeric_limits<double>::infinity()).all());
  }
  // A source on each component: both finite, and the second matches the first by symmetry.
  auto d = HeatGeodesics(two, {3, static_cast<int>(n1) + 3});
  ASSERT_TRUE(d.ok());
  EXPECT_LT((d->head(n1) - d->tail(n1)).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(DijkstraGeodesicTest, BoundsGeodesicsFromAbove) {
  const TriMesh sphere = MakeIcosphere(4);
  auto d = DijkstraGeodesics(sphere, {0});
  ASSERT_TRUE(d.ok()) << d.status();
  const Eigen::VectorXd exact = GreatCircle(sphere, 0);
  // Edges are chords, a hair shorter than arcs (factor 1 - h^2/24 at h ~ 0.06).
  EXPECT_TRUE((d->array() >= 0.999 * exact.array() - 1e-12).all());
  // Edge paths zig-zag: too long on average, more so in the worst directions of the icosphere's triangulation,
  // and far less accurate than the heat method here (measured: docs/results.md, "Figures recorded from earlier
  // measurements"); the bounds below leave a margin over what was measured.
  const RelativeErrors e = Compare(*d, exact, 0.3);
  EXPECT_LT(e.mean, 0.10);
  EXPECT_LT(e.max, 0.25);

  const TriMesh grid = MakeGrid(10, 10);
  auto g = DijkstraGeodesics(grid, {0});
  ASSERT_TRUE(g.ok());
  EXPECT_NEAR((*g)[10], 1.0, 1e-12);                    // along the bottom edge
  EXPECT_NEAR((*g)[120], std::sqrt(2.0), 1e-12);        // along the diagonals of the quads
  EXPECT_NEAR((*g)[2 * 11 + 1], 1.0 / 10 + std::sqrt(2.0) / 10, 1e-12);  // (0.1, 0.2): one step up, one diagonal
}

TEST(GeodesicErrorTest, PerfectMapScoresZero) {
  const TriMesh sphere = MakeIcosphere(3);
  std::vector<int> truth;
  for (int v = 0; v < sphere.num_vertices(); v += 3) truth.push_back(v);
  for (GeodesicMethod method : {GeodesicMethod::kHeat, GeodesicMethod::kDijkstra}) {
    GeodesicErrorOptions options;
    options.method = method;
    auto e = ComputeGeodesicError(sphere, truth, truth, options);
    ASSERT_TRUE(e.ok()) << e.status();
    EXPECT_EQ(e->mean, 0.0);
    EXPECT_EQ(e->median, 0.0);
    EXPECT_EQ(e->method, method == GeodesicMethod::kHeat ? "heat" : "dijkstra");
  }
}

// On the unit square with 20 by 20 cells (h = 0.05, area 1): point k is true vertex (i, j) predicted `step`
// columns to the right, plus as many points predicted exactly (repeated true vertices share a distance field).
void ShiftedMap(int step, std::vector<int>* predicted, std::vector<int>* truth) {
  for (int j = 0; j <= 20; ++j) {
    for (int i = 0; i + step <= 20; ++i) {
      truth->push_back(j * 21 + i);
      predicted->push_back(j * 21 + i + step);
      truth->push_back(j * 21 + i);
      predicted->push_back(j * 21 + i);
    }
  }
}

TEST(GeodesicErrorTest, ShiftedMapScoresTheShift) {
  const TriMesh grid = MakeGrid(20, 20);
  std::vector<int> predicted, truth;
  ShiftedMap(1, &predicted, &truth);
  GeodesicErrorOptions options;
  options.method = GeodesicMethod::kDijkstra;
  auto exact = ComputeGeodesicError(grid, predicted, truth, options);
  ASSERT_TRUE(exact.ok()) << exact.status();
  // Half the errors are 0.05 (score 100 * 0.05 / sqrt(1) = 5), half are 0.
  EXPECT_NEAR(exact->normalization, 1.0, 1e-12);
  EXPECT_NEAR(exact->mean, 2.5, 1e-9);
  EXPECT_NEAR(exact->median, 2.5, 1e-9);  // even count: the mean of the middle 0 and 5
  for (size_t k = 0; k < truth.size(); k += 2) EXPECT_NEAR(exact->distances[k], 0.05, 1e-12);

  // The heat method's Poisson step cannot reproduce the distance's cone at the source: one edge comes out clearly
  // short (whatever the time step; docs/results.md, "Figures recorded from earlier measurements"), five edges
  // within a few percent.
  options.method = GeodesicMethod::kHeat;
  auto one = ComputeGeodesicError(grid, predicted, truth, options);
  ASSERT_TRUE(one.ok()) << one.status();
  EXPECT_NEAR(one->mean, 2.5, 0.5);
  predicted.clear();
  truth.clear();
  ShiftedMap(5, &predicted, &truth);
  auto five = ComputeGeodesicError(grid, predicted, truth, options);
  ASSERT_TRUE(five.ok()) << five.status();
  EXPECT_NEAR(five->mean, 12.5, 0.05 * 12.5);
}

TEST(GeodesicErrorTest, SphereScoreMatchesGreatCircles) {
  const TriMesh sphere = MakeIcosphere(4);
  std::vector<int> predicted, truth;
  for (int k = 0; k < 500; ++k) {
    truth.push_back((k * 7919) % 2562);
    predicted.push_back((k * 104729 + 11) % 2562);
  }
  auto e = ComputeGeodesicError(sphere, predicted, truth);
  ASSERT_TRUE(e.ok()) << e.status();
  double expected = 0;
  for (int k = 0; k < 500; ++k) expected += GreatCircle(sphere, truth[k])[predicted[k]];
  expected *= 100.0 / 500 / e->normalization;
  EXPECT_NEAR(e->normalization, std::sqrt(4 * M_PI), 0.02);
  EXPECT_NEAR(e->mean, expected, 0.02 * expected);
}

TEST(GeodesicErrorTest, BadInputIsInvalidArgument) {
  const TriMesh grid = MakeGrid(4, 4);
  const auto invalid = [](const absl::Status& s) { return s.code() == absl::StatusCode::kInvalidArgument; };
  EXPECT_TRUE(invalid(HeatGeodesicSolver::Create(TriMesh{}).status()));
  EXPECT_TRUE(invalid(DijkstraGeodesics(TriMesh{}, {0}).status()));
  HeatGeodesicOptions zero_time;
  zero_time.time_factor = 0;
  EXPECT_TRUE(invalid(HeatGeodesicSolver::Create(grid, zero_time).status()));
  TriMesh broken = grid;
  broken.F(3, 1) = 99;
  EXPECT_TRUE(invalid(HeatGeodesicSolver::Create(broken).status()));

  auto solver = HeatGeodesicSolver::Create(grid);
  ASSERT_TRUE(solver.ok());
  EXPECT_TRUE(invalid((*solver)->Distances({25}).status()));
  EXPECT_TRUE(invalid((*solver)->Distances({-1}).status()));
  EXPECT_TRUE(invalid((*solver)->Distances({}).status()));
  EXPECT_TRUE(invalid(DijkstraGeodesics(grid, {25}).status()));
  EXPECT_THAT(std::string((*solver)->Distances({0, 30}).status().message()), ::testing::HasSubstr("30"));

  EXPECT_TRUE(invalid(ComputeGeodesicError(grid, {1, 2}, {1}).status()));
  EXPECT_TRUE(invalid(ComputeGeodesicError(grid, {}, {}).status()));
  EXPECT_TRUE(invalid(ComputeGeodesicError(grid, {1}, {40}).status()));
}

}  // namespace
}  // namespace meshae
