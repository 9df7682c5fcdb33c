#include "core/spectral/geodesics.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <queue>
#include <thread>
#include <unordered_map>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/mesh/normalization.h"
#include "core/spectral/eigensolver_ldlt.h"
#include "core/spectral/face_gradients.h"
#include "core/spectral/laplacian.h"

namespace meshae {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

// Source columns per pass of DistancesFromEach: enough to fill the 16-wide solve kernels of SparseLdlt on each
// thread, few enough that the #V by kColumns blocks stay small (5 MB at 10k vertices).
constexpr int kColumns = 64;

absl::Status CheckMesh(const TriMesh& mesh) {
  if (mesh.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("geodesics need a non-empty mesh, got ", mesh.num_vertices(), " vertices and ",
                     mesh.num_faces(), " faces"));
  }
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int v = mesh.F(f, c);
      if (v < 0 || v >= mesh.num_vertices()) {
        return absl::InvalidArgumentError(absl::StrCat("face ", f, " refers to vertex ", v, " outside [0, ",
                                                       mesh.num_vertices(), ")"));
      }
    }
  }
  for (int64_t v = 0; v < mesh.num_vertices(); ++v) {
    if (!mesh.V.row(v).allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("vertex ", v, " has a non-finite coordinate"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckVertices(absl::Span<const int> vertices, int64_t num_vertices, const char* what) {
  if (vertices.empty()) return absl::InvalidArgumentError(absl::StrCat("no ", what, " vertices given"));
  for (size_t k = 0; k < vertices.size(); ++k) {
    if (vertices[k] < 0 || vertices[k] >= num_vertices) {
      return absl::InvalidArgumentError(absl::StrCat(what, " vertex ", vertices[k], " (entry ", k,
                                                     ") outside [0, ", num_vertices, ")"));
    }
  }
  return absl::OkStatus();
}

// Connected components through faces (union-find), labelled 0, 1, ...; vertices in no face are components of
// their own.
std::vector<int> ComponentLabels(const TriMesh& mesh, int* num_components) {
  std::vector<int> parent(mesh.num_vertices());
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&parent](int v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    const int a = find(mesh.F(f, 0));
    parent[find(mesh.F(f, 1))] = a;
    parent[find(mesh.F(f, 2))] = a;
  }
  std::vector<int> label(parent.size(), -1);
  *num_components = 0;
  for (int v = 0; v < static_cast<int>(parent.size()); ++v) {
    int& root_label = label[find(v)];
    if (root_label < 0) root_label = (*num_components)++;
    label[v] = root_label;
  }
  return label;
}

// Vertices on an edge that only one face uses.
std::vector<char> BoundaryVertices(const TriMesh& mesh) {
  std::vector<std::pair<int, int>> edges;
  edges.reserve(3 * mesh.num_faces());
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int a = mesh.F(f, c), b = mesh.F(f, (c + 1) % 3);
      edges.emplace_back(std::min(a, b), std::max(a, b));
    }
  }
  std::sort(edges.begin(), edges.end());
  std::vector<char> boundary(mesh.num_vertices(), 0);
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    while (j < edges.size() && edges[j] == edges[i]) ++j;
    if (j - i == 1) boundary[edges[i].first] = boundary[edges[i].second] = 1;
    i = j;
  }
  return boundary;
}

// Edge graph in compressed rows (both directions; an edge shared by two faces appears twice, harmless for
// Dijkstra and cheaper than deduplicating).
struct EdgeGraph {
  std::vector<int> offsets, neighbours;
  std::vector<double> lengths;
};

EdgeGraph BuildEdgeGraph(const TriMesh& mesh) {
  EdgeGraph g;
  const int64_t n = mesh.num_vertices();
  std::vector<int> degree(n + 1, 0);
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    for (int c = 0; c < 3; ++c) degree[mesh.F(f, c) + 1] += 2;
  }
  g.offsets.assign(n + 1, 0);
  std::partial_sum(degree.begin(), degree.end(), g.offsets.begin());
  g.neighbours.resize(g.offsets[n]);
  g.lengths.resize(g.offsets[n]);
  std::vector<int> fill(g.offsets.begin(), g.offsets.end() - 1);
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int a = mesh.F(f, c), b = mesh.F(f, (c + 1) % 3);
      const double len = (mesh.V.row(a) - mesh.V.row(b)).norm();
      g.neighbours[fill[a]] = b;
      g.lengths[fill[a]++] = len;
      g.neighbours[fill[b]] = a;
      g.lengths[fill[b]++] = len;
    }
  }
  return g;
}

// Multi-source Dijkstra. With `targets`, stops once all of them are settled (the scorer only needs a few
// vertices near each source); entries not settled by then are left at their tentative value or +infinity.
Eigen::VectorXd RunDijkstra(const EdgeGraph& g, absl::Span<const int> sources, absl::Span<const int> targets = {}) {
  const int n = static_cast<int>(g.offsets.size()) - 1;
  Eigen::VectorXd dist = Eigen::VectorXd::Constant(n, kInfinity);
  std::vector<char> settled(n, 0);
  std::vector<char> wanted;
  int remaining = 0;
  if (!targets.empty()) {
    wanted.assign(n, 0);
    for (int t : targets) {
      if (!wanted[t]) ++remaining;
      wanted[t] = 1;
    }
  }
  using Entry = std::pair<double, int>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> queue;
  for (int s : sources) {
    dist[s] = 0;
    queue.emplace(0.0, s);
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (settled[v]) continue;
    settled[v] = 1;
    if (!wanted.empty() && wanted[v] && --remaining == 0) break;
    for (int p = g.offsets[v]; p < g.offsets[v + 1]; ++p) {
      const int w = g.neighbours[p];
      const double nd = d + g.lengths[p];
      if (nd < dist[w]) {
        dist[w] = nd;
        queue.emplace(nd, w);
      }
    }
  }
  return dist;
}

}  // namespace

struct HeatGeodesicSolver::Impl {
  int64_t n = 0;
  double t = 0;
  int threads = 1;
  FaceMatrix F;
  // Per face f with corner vertices u_f = u(F.row(f)):
  //   grad u = grad_basis[f] u_f, columns the gradients N x e_c / 2A of the hat functions (e_c the edge opposite
  //     corner c, counter-clockwise); zero for degenerate faces, which then carry no field;
  //   div_f = divergence[f] X, the integrated divergence at the three corners: 1/2 sum over the corner's two
  //     edges of cot(opposite angle) <edge, X>, with the cot of CotanLaplacian so that div(grad u) = -L u
  //     exactly.
  std::vector<Eigen::Matrix3d> grad_basis, divergence;
  std::vector<int> component;
  int num_components = 0;
  SparseLdlt heat, poisson;
  // With average_boundary_conditions on a mesh with boundary: M + t L with the boundary rows and columns replaced
  // by the identity (u = 0 there), and which vertices are on the boundary.
  std::unique_ptr<SparseLdlt> dirichlet;
  std::vector<char> on_boundary;

  // B (#V by k): right-hand sides of the heat step in, unshifted Poisson solutions out.
  void Solve(Eigen::MatrixXd& B) const {
    if (dirichlet != nullptr) {
      Eigen::MatrixXd D = B;
      for (int64_t v = 0; v < n; ++v) {
        if (on_boundary[v]) D.row(v).setZero();
      }
      dirichlet->Solve(D, threads);
      heat.Solve(B, threads);
      B = 0.5 * (B + D);
    } else {
      heat.Solve(B, threads);
    }
    // rhs = -div X (L is minus the Laplacian). Vertex-major copies let each face load its two 3-by-3 matrices
    // once and update all columns in one vectorisable inner loop (measured faster than column by column:
    // docs/benchmarks.md, "Figures recorded from earlier measurements"); threads take separate column ranges.
    using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    const Eigen::Index k = B.cols();
    const RowMajorMatrix U = B;
    RowMajorMatrix R = RowMajorMatrix::Zero(n, k);
    auto fields = [&](Eigen::Index c0, Eigen::Index c1) {
      for (int64_t f = 0; f < F.rows(); ++f) {
        const Eigen::Matrix3d& G = grad_basis[f];
        const Eigen::Matrix3d& D = divergence[f];
        const double* u0 = U.row(F(f, 0)).data();
        const double* u1 = U.row(F(f, 1)).data();
        const double* u2 = U.row(F(f, 2)).data();
        double* r0 = R.row(F(f, 0)).data();
        double* r1 = R.row(F(f, 1)).data();
        double* r2 = R.row(F(f, 2)).data();
        for (Eigen::Index j = c0; j < c1; ++j) {
          const double gx = G(0, 0) * u0[j] + G(0, 1) * u1[j] + G(0, 2) * u2[j];
          const double gy = G(1, 0) * u0[j] + G(1, 1) * u1[j] + G(1, 2) * u2[j];
          const double gz = G(2, 0) * u0[j] + G(2, 1) * u1[j] + G(2, 2) * u2[j];
          const double norm2 = gx * gx + gy * gy + gz * gz;
          // No heat reached this face (another component), or a degenerate face: no field.
          const double s = norm2 > 0 ? 1.0 / std::sqrt(norm2) : 0.0;  // div of X = -grad / |grad|, negated
          r0[j] += s * (D(0, 0) * gx + D(0, 1) * gy + D(0, 2) * gz);
          r1[j] += s * (D(1, 0) * gx + D(1, 1) * gy + D(1, 2) * gz);
          r2[j] += s * (D(2, 0) * gx + D(2, 1) * gy + D(2, 2) * gz);
        }
      }
    };
    const int t = static_cast<int>(std::min<Eigen::Index>(threads, k));
    std::vector<std::thread> pool;
    for (int i = 1; i < t; ++i) pool.emplace_back(fields, k * i / t, k * (i + 1) / t);
    fields(0, k / t);
    for (auto& th : pool) th.join();
    B = R;
    poisson.Solve(B, threads);
  }

  // Shifts each component with sources so that the mean over its sources is 0 (the heat method leaves the
  // additive constant free), clamps the small negative values near the sources and gives +infinity elsewhere.
  void Finish(Eigen::Ref<Eigen::VectorXd> phi, absl::Span<const int> sources) const {
    std::vector<double> sum(num_components, 0.0);
    std::vector<int> count(num_components, 0);
    for (int s : sources) {
      sum[component[s]] += phi[s];
      ++count[component[s]];
    }
    for (int64_t v = 0; v < n; ++v) {
      const int c = component[v];
      phi[v] = count[c] == 0 ? kInfinity : std::max(0.0, phi[v] - sum[c] / count[c]);
    }
    for (int s : sources) phi[s] = 0;
  }
};

HeatGeodesicSolver::HeatGeodesicSolver(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
HeatGeodesicSolver::~HeatGeodesicSolver() = default;

double HeatGeodesicSolver::time_step() const { return impl_->t; }
int64_t HeatGeodesicSolver::num_vertices() const { return impl_->n; }

absl::StatusOr<std::unique_ptr<HeatGeodesicSolver>> HeatGeodesicSolver::Create(const TriMesh& mesh,
                                                                                const HeatGeodesicOptions& options) {
  if (absl::Status s = CheckMesh(mesh); !s.ok()) return s;
  if (!(options.time_factor > 0) || !std::isfinite(options.time_factor)) {
    return absl::InvalidArgumentError(absl::StrCat("time_factor must be positive, got ", options.time_factor));
  }
  auto impl = std::make_unique<Impl>();
  Impl& m = *impl;
  m.n = mesh.num_vertices();
  m.F = mesh.F;
  m.threads = std::max(1, options.threads);
  m.component = ComponentLabels(mesh, &m.num_components);

  const int64_t nf = mesh.num_faces();
  m.grad_basis.assign(nf, Eigen::Matrix3d::Zero());
  m.divergence.assign(nf, Eigen::Matrix3d::Zero());
  double edge_sum = 0;
  std::vector<char> referenced(m.n, 0);
  for (int64_t f = 0; f < nf; ++f) {
    Eigen::Vector3d p[3];
    for (int c = 0; c < 3; ++c) {
      p[c] = mesh.V.row(mesh.F(f, c)).transpose();
      referenced[mesh.F(f, c)] = 1;
    }
    for (int c = 0; c < 3; ++c) {
      // Edge a-b = corners c, c + 1, opposite the corner o = c + 2.
      const int a = c, b = (c + 1) % 3, o = (c + 2) % 3;
      const Eigen::Vector3d e = p[b] - p[a], u = p[a] - p[o], v = p[b] - p[o];
      const double half_cot = 0.5 * u.dot(v) / (u.cross(v).norm() + 1e-10);
      m.divergence[f].row(a) += half_cot * e.transpose();
      m.divergence[f].row(b) -= half_cot * e.transpose();
      edge_sum += e.norm();
    }
    m.grad_basis[f] = HatGradientsOfFace(p).grads;  // zero for zero-area faces
  }
  const double h = edge_sum / (3.0 * nf);
  if (!(h > 0)) return absl::InvalidArgumentError("all faces have zero-length edges");
  m.t = options.time_factor * h * h;

  const LaplacianAndMass lm = CotanLaplacian(mesh.V, mesh.F);
  SparseMatrixD heat_op = lm.L * m.t;
  heat_op += SparseMatrixD(lm.M.asDiagonal());
  if (!m.heat.Factor(heat_op)) return absl::InternalError("factorisation of M + t L failed");
  if (options.average_boundary_conditions) {
    m.on_boundary = BoundaryVertices(mesh);
    if (std::find(m.on_boundary.begin(), m.on_boundary.end(), 1) != m.on_boundary.end()) {
      std::vector<Eigen::Triplet<double>> entries;
      for (int col = 0; col < heat_op.outerSize(); ++col) {
        for (SparseMatrixD::InnerIterator it(heat_op, col); it; ++it) {
          if (!m.on_boundary[it.row()] && !m.on_boundary[col]) entries.emplace_back(it.row(), col, it.value());
        }
        if (m.on_boundary[col]) entries.emplace_back(col, col, 1.0);
      }
      SparseMatrixD dirichlet_op(m.n, m.n);
      dirichlet_op.setFromTriplets(entries.begin(), entries.end());
      m.dirichlet = std::make_unique<SparseLdlt>();
      if (!m.dirichlet->Factor(dirichlet_op)) {
        return absl::InternalError("factorisation of the Dirichlet heat system failed");
      }
    }
  }

  // L is singular (constants on each component). A shift of 1e-8 relative to the Laplacian's scale makes it
  // definite; it changes phi by a constant per component, which Finish removes, and by ~1e-8 relative otherwise.
  // Vertices in no face have an empty row in L and a tiny mass: they get a unit diagonal instead, so the pivots
  // stay well away from zero.
  const double shift = 1e-8 * lm.L.diagonal().sum() / lm.M.sum();
  Eigen::VectorXd diag = shift * lm.M;
  const double unit = lm.L.diagonal().mean();
  for (int64_t v = 0; v < m.n; ++v) {
    if (!referenced[v]) diag[v] = unit;
  }
  SparseMatrixD poisson_op = lm.L;
  poisson_op += SparseMatrixD(diag.asDiagonal());
  if (!m.poisson.Factor(poisson_op)) return absl::InternalError("factorisation of the Poisson system failed");
  return std::unique_ptr<HeatGeodesicSolver>(new HeatGeodesicSolver(std::move(impl)));
}

absl::StatusOr<Eigen::VectorXd> HeatGeodesicSolver::Distances(absl::Span<const int> sources) const {
  if (absl::Status s = CheckVertices(sources, impl_->n, "source"); !s.ok()) return s;
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(impl_->n, 1);
  for (int s : sources) B(s, 0) = 1;
  impl_->Solve(B);
  impl_->Finish(B.col(0), sources);
  return Eigen::VectorXd(B.col(0));
}

absl::StatusOr<Eigen::MatrixXd> HeatGeodesicSolver::DistancesFromEach(absl::Span<const int> sources) const {
  if (absl::Status s = CheckVertices(sources, impl_->n, "source"); !s.ok()) return s;
  const Eigen::Index k = static_cast<Eigen::Index>(sources.size());
  Eigen::MatrixXd out(impl_->n, k);
  for (Eigen::Index c0 = 0; c0 < k; c0 += kColumns) {
    const Eigen::Index w = std::min<Eigen::Index>(kColumns, k - c0);
    Eigen::MatrixXd B = Eigen::MatrixXd::Zero(impl_->n, w);
    for (Eigen::Index c = 0; c < w; ++c) B(sources[c0 + c], c) = 1;
    impl_->Solve(B);
    for (Eigen::Index c = 0; c < w; ++c) impl_->Finish(B.col(c), sources.subspan(c0 + c, 1));
    out.middleCols(c0, w) = B;
  }
  return out;
}

absl::StatusOr<Eigen::VectorXd> HeatGeodesics(const TriMesh& mesh, absl::Span<const int> sources,
                                              const HeatGeodesicOptions& options) {
  if (absl::Status s = CheckMesh(mesh); !s.ok()) return s;
  if (absl::Status s = CheckVertices(sources, mesh.num_vertices(), "source"); !s.ok()) return s;
  absl::StatusOr<std::unique_ptr<HeatGeodesicSolver>> solver = HeatGeodesicSolver::Create(mesh, options);
  if (!solver.ok()) return solver.status();
  return (*solver)->Distances(sources);
}

absl::StatusOr<Eigen::VectorXd> DijkstraGeodesics(const TriMesh& mesh, absl::Span<const int> sources) {
  if (absl::Status s = CheckMesh(mesh); !s.ok()) return s;
  if (absl::Status s = CheckVertices(sources, mesh.num_vertices(), "source"); !s.ok()) return s;
  return RunDijkstra(BuildEdgeGraph(mesh), sources);
}

absl::StatusOr<GeodesicError> ComputeGeodesicError(const TriMesh& target, absl::Span<const int> predicted,
                                                   absl::Span<const int> true_vertices,
                                                   const GeodesicErrorOptions& options) {
  if (absl::Status s = CheckMesh(target); !s.ok()) return s;
  if (predicted.size() != true_vertices.size()) {
    return absl::InvalidArgumentError(absl::StrCat("got ", predicted.size(), " predicted and ",
                                                   true_vertices.size(), " true vertices"));
  }
  if (absl::Status s = CheckVertices(predicted, target.num_vertices(), "predicted"); !s.ok()) return s;
  if (absl::Status s = CheckVertices(true_vertices, target.num_vertices(), "true"); !s.ok()) return s;

  const double area = SurfaceArea(target);
  if (!(area > 0)) return absl::InvalidArgumentError(absl::StrCat("target has surface area ", area));

  // Points grouped by true vertex: one distance field per distinct true vertex, read at the predicted vertices.
  std::unordered_map<int, std::vector<int>> points_of;
  std::vector<int> distinct;
  for (int k = 0; k < static_cast<int>(true_vertices.size()); ++k) {
    auto [it, inserted] = points_of.try_emplace(true_vertices[k]);
    if (inserted) distinct.push_back(true_vertices[k]);
    it->second.push_back(k);
  }

  GeodesicError result;
  result.distances.resize(static_cast<Eigen::Index>(predicted.size()));
  if (options.method == GeodesicMethod::kHeat) {
    result.method = "heat";
    absl::StatusOr<std::unique_ptr<HeatGeodesicSolver>> solver = HeatGeodesicSolver::Create(target, options.heat);
    if (!solver.ok()) return solver.status();
    for (size_t c0 = 0; c0 < distinct.size(); c0 += kColumns) {
      const absl::Span<const int> batch = absl::MakeConstSpan(distinct).subspan(c0, kColumns);
      absl::StatusOr<Eigen::MatrixXd> fields = (*solver)->DistancesFromEach(batch);
      if (!fields.ok()) return fields.status();
      for (size_t c = 0; c < batch.size(); ++c) {
        for (int k : points_of[batch[c]]) result.distances[k] = (*fields)(predicted[k], c);
      }
    }
  } else {
    result.method = "dijkstra";
    const EdgeGraph graph = BuildEdgeGraph(target);
    std::vector<int> targets;
    for (int t : distinct) {
      targets.clear();
      for (int k : points_of[t]) targets.push_back(predicted[k]);
      const Eigen::VectorXd dist = RunDijkstra(graph, {&t, 1}, targets);
      for (int k : points_of[t]) result.distances[k] = dist[predicted[k]];
    }
  }

  result.normalization = std::sqrt(area);
  Eigen::VectorXd scaled = result.distances * (100.0 / result.normalization);
  result.mean = scaled.mean();
  const Eigen::Index mid = scaled.size() / 2;
  std::nth_element(scaled.data(), scaled.data() + mid, scaled.data() + scaled.size());
  result.median = scaled[mid];
  if (scaled.size() % 2 == 0) {
    result.median = 0.5 * (result.median + *std::max_element(scaled.data(), scaled.data() + mid));
  }
  return result;
}

}  // namespace meshae
