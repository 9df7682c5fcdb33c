#include "core/data/sphere_tessellation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <unordered_map>
#include <unordered_set>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/data/deterministic_random.h"
#include "core/mesh/primitives.h"

extern "C" {
#include "libqhull_r/qhull_ra.h"
}

namespace meshae {
namespace {

using Eigen::Vector3d;
using Face = std::array<int, 3>;

uint64_t UndirectedKey(int a, int b) {
  const uint32_t lo = static_cast<uint32_t>(std::min(a, b)), hi = static_cast<uint32_t>(std::max(a, b));
  return (static_cast<uint64_t>(hi) << 32) | lo;
}
uint64_t DirectedKey(int from, int to) {
  return (static_cast<uint64_t>(static_cast<uint32_t>(from)) << 32) | static_cast<uint32_t>(to);
}

// Cotangent of the angle at `apex` in the triangle (a, b, apex).
double CotangentAt(const Vector3d& apex, const Vector3d& a, const Vector3d& b) {
  const Vector3d da = a - apex, db = b - apex;
  return da.dot(db) / (da.cross(db).norm() + 1e-300);
}

// Draws `count` sphere points with density proportional to the area element of `map`, estimated as the mapped
// area of icosphere triangles. Stratified: the i-th point comes from the i-th of `count` equal slices of the
// cumulative area, and the icosphere's faces are ordered hierarchically (children of a face are consecutive),
// so the slices are spatially compact and the sample has no large holes or clumps.
std::vector<Vector3d> SampleByMappedArea(const SphereMap& map, int count, int subdivisions,
                                         DeterministicRandom& random, double& mapped_area) {
  const TriMesh ico = MakeIcosphere(subdivisions);
  std::vector<Vector3d> mapped(ico.num_vertices());
  for (int64_t v = 0; v < ico.num_vertices(); ++v) mapped[v] = map(ico.V.row(v).transpose());
  std::vector<double> cumulative(ico.num_faces());
  double total = 0.0;
  for (int64_t f = 0; f < ico.num_faces(); ++f) {
    const Vector3d& a = mapped[ico.F(f, 0)];
    total += 0.5 * (mapped[ico.F(f, 1)] - a).cross(mapped[ico.F(f, 2)] - a).norm();
    cumulative[f] = total;
  }
  std::vector<Vector3d> points(count);
  for (int i = 0; i < count; ++i) {
    const double target = (i + random.Uniform()) / count * total;
    const int64_t f = std::min<int64_t>(
        ico.num_faces() - 1, std::upper_bound(cumulative.begin(), cumulative.end(), target) - cumulative.begin());
    // Uniform barycentric coordinates (the square root folds the unit square onto the triangle evenly).
    const double r1 = std::sqrt(random.Uniform()), r2 = random.Uniform();
    const Vector3d p = (1 - r1) * ico.V.row(ico.F(f, 0)).transpose() +
                       r1 * (1 - r2) * ico.V.row(ico.F(f, 1)).transpose() +
                       r1 * r2 * ico.V.row(ico.F(f, 2)).transpose();
    points[i] = p.normalized();
  }
  mapped_area = total;
  return points;
}

}  // namespace

absl::StatusOr<std::vector<Face>> SphereHullTriangles(const std::vector<Vector3d>& points) {
  std::vector<coordT> coords(3 * points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    for (int d = 0; d < 3; ++d) coords[3 * i + d] = points[i][d];
  }
  qhT qh_storage;
  qhT* qh = &qh_storage;
  qh_zero(qh, stderr);
  // "Qt": triangulate any non-simplicial facet (four or more cocircular points) so that every facet is a triangle.
  char flags[] = "qhull Qt";
  const int exit_code = qh_new_qhull(qh, 3, static_cast<int>(points.size()), coords.data(), /*ismalloc=*/False,
                                     flags, /*outfile=*/nullptr, /*errfile=*/stderr);
  std::vector<Face> faces;
  if (exit_code == 0) {
    faces.reserve(2 * points.size());
    facetT* facet;
    FORALLfacets {
      Face face;
      int corners = 0;
      vertexT *vertex, **vertexp;
      FOREACHvertex_(facet->vertices) {
        if (corners < 3) face[corners] = qh_pointid(qh, vertex->point);
        ++corners;
      }
      if (corners != 3) continue;  // cannot happen with "Qt"; skipped rather than trusted
      const Vector3d& a = points[face[0]];
      const Vector3d& b = points[face[1]];
      const Vector3d& c = points[face[2]];
      // Outward: the normal points away from the sphere's centre, i.e. along the facet's position.
      if ((b - a).cross(c - a).dot(a + b + c) < 0) std::swap(face[1], face[2]);
      faces.push_back(face);
    }
  }
  qh_freeqhull(qh, !qh_ALL);
  int still_allocated = 0, bytes_still_allocated = 0;
  qh_memfreeshort(qh, &still_allocated, &bytes_still_allocated);
  if (exit_code != 0) {
    return absl::InternalError(absl::StrCat("qhull failed with exit code ", exit_code, " on ", points.size(),
                                            " sphere points"));
  }
  return faces;
}

int FlipTowardsDelaunay(const std::vector<Vector3d>& X, std::vector<Face>& faces) {
  const int nf = static_cast<int>(faces.size());
  // Half-edge e of face f runs from faces[f][e] to faces[f][(e + 1) % 3]; its twin is (twin_face, twin_edge).
  std::vector<std::array<int, 3>> twin_face(nf), twin_edge(nf);
  std::unordered_map<uint64_t, int> half_edges;
  half_edges.reserve(3 * nf);
  for (int f = 0; f < nf; ++f) {
    for (int e = 0; e < 3; ++e) half_edges.emplace(DirectedKey(faces[f][e], faces[f][(e + 1) % 3]), 3 * f + e);
  }
  std::unordered_set<uint64_t> edges;
  edges.reserve(3 * nf);
  for (int f = 0; f < nf; ++f) {
    for (int e = 0; e < 3; ++e) {
      const int a = faces[f][e], b = faces[f][(e + 1) % 3];
      const auto twin = half_edges.find(DirectedKey(b, a));
      if (twin == half_edges.end()) return 0;  // not closed or not oriented: leave it alone
      twin_face[f][e] = twin->second / 3;
      twin_edge[f][e] = twin->second % 3;
      edges.insert(UndirectedKey(a, b));
    }
  }

  std::vector<int> pending;
  pending.reserve(3 * nf);
  for (int h = 3 * nf - 1; h >= 0; --h) pending.push_back(h);
  int flips = 0;
  const int max_flips = 50 * nf;  // the surface is not flat, so guard against cycling
  while (!pending.empty() && flips < max_flips) {
    const int f = pending.back() / 3, e = pending.back() % 3;
    pending.pop_back();
    const int g = twin_face[f][e], eg = twin_edge[f][e];
    const int i = faces[f][e], j = faces[f][(e + 1) % 3], k = faces[f][(e + 2) % 3];
    const int l = faces[g][(eg + 2) % 3];
    if (k == l) continue;
    if (CotangentAt(X[k], X[i], X[j]) + CotangentAt(X[l], X[j], X[i]) >= -1e-12) continue;  // already Delaunay
    if (edges.count(UndirectedKey(k, l))) continue;  // the flip would duplicate an edge
    // New faces (k, i, l) and (l, j, k); refuse flips that would fold them over each other.
    const Vector3d old_normal = (X[j] - X[i]).cross(X[k] - X[i]) + (X[i] - X[j]).cross(X[l] - X[j]);
    const Vector3d n1 = (X[i] - X[k]).cross(X[l] - X[k]);
    const Vector3d n2 = (X[j] - X[l]).cross(X[k] - X[l]);
    if (n1.dot(n2) <= 0 || n1.dot(old_normal) <= 0 || n2.dot(old_normal) <= 0) continue;

    const int fa = twin_face[f][(e + 1) % 3], ea = twin_edge[f][(e + 1) % 3];     // across j -> k
    const int fb = twin_face[f][(e + 2) % 3], eb = twin_edge[f][(e + 2) % 3];     // across k -> i
    const int fc = twin_face[g][(eg + 1) % 3], ec = twin_edge[g][(eg + 1) % 3];   // across i -> l
    const int fd = twin_face[g][(eg + 2) % 3], ed = twin_edge[g][(eg + 2) % 3];   // across l -> j
    faces[f] = {k, i, l};
    faces[g] = {l, j, k};
    twin_face[f] = {fb, fc, g};
    twin_edge[f] = {eb, ec, 2};
    twin_face[g] = {fd, fa, f};
    twin_edge[g] = {ed, ea, 2};
    twin_face[fb][eb] = f, twin_edge[fb][eb] = 0;
    twin_face[fc][ec] = f, twin_edge[fc][ec] = 1;
    twin_face[fd][ed] = g, twin_edge[fd][ed] = 0;
    twin_face[fa][ea] = g, twin_edge[fa][ea] = 1;
    edges.erase(UndirectedKey(i, j));
    edges.insert(UndirectedKey(k, l));
    ++flips;
    for (int h : {3 * f, 3 * f + 1, 3 * g, 3 * g + 1}) pending.push_back(h);
  }
  return flips;
}

namespace {

// Sphere-hull triangulation of `points` in which every point is a vertex. A point that Qhull does not keep as a
// vertex (it nearly coincides with another) is moved into one of the largest triangles and the hull recomputed.
absl::StatusOr<std::vector<Face>> HullWithEveryPoint(const SphereMap& map, std::vector<Vector3d>& points) {
  const int n = static_cast<int>(points.size());
  for (int attempt = 0; attempt < 4; ++attempt) {
    auto hull = SphereHullTriangles(points);
    if (!hull.ok()) return hull.status();
    std::vector<char> used(n, 0);
    for (const Face& face : *hull) {
      for (int v : face) used[v] = 1;
    }
    std::vector<int> lost;
    for (int v = 0; v < n; ++v) {
      if (!used[v]) lost.push_back(v);
    }
    if (lost.empty()) return hull;
    std::vector<double> area(hull->size());
    std::vector<int> by_area(hull->size());
    for (size_t f = 0; f < hull->size(); ++f) {
      const Face& t = (*hull)[f];
      const Vector3d a = map(points[t[0]]), b = map(points[t[1]]), c = map(points[t[2]]);
      area[f] = (b - a).cross(c - a).norm();
      by_area[f] = static_cast<int>(f);
    }
    const size_t k = std::min(lost.size(), hull->size());
    std::partial_sort(by_area.begin(), by_area.begin() + k, by_area.end(),
                      [&](int a, int b) { return area[a] > area[b] || (area[a] == area[b] && a < b); });
    for (size_t i = 0; i < lost.size(); ++i) {
      const Face& t = (*hull)[by_area[i % k]];
      points[lost[i]] = (points[t[0]] + points[t[1]] + points[t[2]]).normalized();
    }
  }
  return absl::InternalError(absl::StrCat("sphere points keep falling off their convex hull (", n, " points)"));
}

// Two unit vectors completing u to a right-handed orthonormal basis.
void TangentBasis(const Vector3d& u, Vector3d& e1, Vector3d& e2) {
  const Vector3d helper = std::abs(u.x()) < 0.9 ? Vector3d::UnitX() : Vector3d::UnitY();
  e1 = (helper - helper.dot(u) * u).normalized();
  e2 = u.cross(e1);
}

constexpr double kDifferenceStep = 1e-6;  // finite-difference step on the unit sphere

// d map / d(e1, e2) at u, by forward differences from the known value mapped_u = map(u).
Eigen::Matrix<double, 3, 2> MapJacobian(const SphereMap& map, const Vector3d& u, const Vector3d& mapped_u,
                                        const Vector3d& e1, const Vector3d& e2) {
  Eigen::Matrix<double, 3, 2> jacobian;
  jacobian.col(0) = (map((u + kDifferenceStep * e1).normalized()) - mapped_u) / kDifferenceStep;
  jacobian.col(1) = (map((u + kDifferenceStep * e2).normalized()) - mapped_u) / kDifferenceStep;
  return jacobian;
}

// Whether the mesh covers the surface once, without folds: every triangle faces the way the surface does at its
// three corners (the surface normal is the image of the sphere's outward orientation under the map), and the
// mesh area matches the surface area (a closed mesh with no fold could still wrap around the surface twice).
// The connectivity maintained by surface flips is usually such a mesh even where it is not an embedding of the
// sphere: where the map is strongly anisotropic, a quad can be convex on the surface but not on the sphere.
bool CoversSurfaceOnce(const SphereMap& map, const std::vector<Vector3d>& points,
                       const std::vector<Vector3d>& mapped, const std::vector<Face>& faces, double surface_area) {
  const size_t n = points.size();
  std::vector<Vector3d> normal(n);
  for (size_t v = 0; v < n; ++v) {
    Vector3d e1, e2;
    TangentBasis(points[v], e1, e2);
    const Eigen::Matrix<double, 3, 2> jacobian = MapJacobian(map, points[v], mapped[v], e1, e2);
    normal[v] = jacobian.col(0).cross(jacobian.col(1));  // e1 x e2 = u: outward on the sphere
  }
  double area = 0.0;
  for (const Face& t : faces) {
    const Vector3d face_normal = (mapped[t[1]] - mapped[t[0]]).cross(mapped[t[2]] - mapped[t[0]]);
    for (int v : t) {
      if (face_normal.dot(normal[v]) <= 0) return false;
    }
    area += 0.5 * face_normal.norm();
  }
  return std::abs(area - surface_area) < 0.1 * surface_area;
}

// One Lloyd-like step measured on the mapped surface: every vertex heads for the area-weighted mean of the
// centroids of its triangles (in 3D), and the sphere point that maps there is found by a Gauss-Newton step with
// the map's Jacobian. Working on the surface rather than on the sphere matters where the map is strongly
// anisotropic and changes quickly (thin limbs seen from the centre of the body), where sphere-space averages are
// far off. Updates `mapped` along with `points`.
void RelaxOnSurface(const SphereMap& map, const std::vector<Face>& faces, std::vector<Vector3d>& points,
                    std::vector<Vector3d>& mapped) {
  const int n = static_cast<int>(points.size());
  std::vector<Vector3d> target(n, Vector3d::Zero());
  std::vector<double> weight(n, 0.0);
  // Neighbours in compressed rows (each listed once per incident face, which is harmless).
  std::vector<int> first(n + 1, 0), neighbours(6 * faces.size());
  for (const Face& t : faces) {
    for (int v : t) first[v + 1] += 2;
  }
  for (int v = 0; v < n; ++v) first[v + 1] += first[v];
  std::vector<int> fill(first.begin(), first.end() - 1);
  for (const Face& t : faces) {
    const double area = (mapped[t[1]] - mapped[t[0]]).cross(mapped[t[2]] - mapped[t[0]]).norm();
    const Vector3d centroid = (mapped[t[0]] + mapped[t[1]] + mapped[t[2]]) / 3.0;
    for (int c = 0; c < 3; ++c) {
      target[t[c]] += area * centroid;
      weight[t[c]] += area;
      neighbours[fill[t[c]]++] = t[(c + 1) % 3];
      neighbours[fill[t[c]]++] = t[(c + 2) % 3];
    }
  }
  // Every point moves against the old positions of its neighbours (a Jacobi sweep), so the result does not depend
  // on the order of the points.
  const std::vector<Vector3d> old_mapped = mapped;
  for (int v = 0; v < n; ++v) {
    if (weight[v] <= 0) continue;
    const Vector3d u = points[v];
    Vector3d e1, e2;
    TangentBasis(u, e1, e2);
    const Eigen::Matrix<double, 3, 2> jacobian = MapJacobian(map, u, old_mapped[v], e1, e2);
    const Eigen::Matrix2d normal_matrix = jacobian.transpose() * jacobian;
    if (!(normal_matrix.determinant() > 0)) continue;
    Eigen::Vector2d step =
        normal_matrix.ldlt().solve(jacobian.transpose() * (target[v] / weight[v] - old_mapped[v]));
    double longest2 = 0.0;
    for (int k = first[v]; k < first[v + 1]; ++k) {
      longest2 = std::max(longest2, (old_mapped[neighbours[k]] - old_mapped[v]).squaredNorm());
    }
    // Accept a step only if what the map actually does is safe: it closes at most 40% of the gap to any neighbour
    // (two neighbours heading for each other never meet; moving away is free, which is what separates
    // near-duplicates), goes no farther than half the longest incident edge, and agrees with the linear
    // prediction to within half its length. Otherwise halve it: the map is too curved at that scale.
    for (int attempt = 0; attempt < 5; ++attempt, step *= 0.5) {
      const Vector3d candidate = (u + step.x() * e1 + step.y() * e2).normalized();
      const Vector3d image = map(candidate);
      const Vector3d moved = image - old_mapped[v], predicted = jacobian * step;
      bool safe = moved.squaredNorm() <= 0.25 * longest2 &&
                  (moved - predicted).squaredNorm() <= 0.25 * predicted.squaredNorm();
      for (int k = first[v]; safe && k < first[v + 1]; ++k) {
        const Vector3d gap = old_mapped[neighbours[k]] - old_mapped[v];
        safe = moved.dot(gap) <= 0.4 * gap.squaredNorm();
      }
      if (safe) {
        points[v] = candidate;
        mapped[v] = image;
        break;
      }
    }
  }
}

}  // namespace

absl::StatusOr<SphereTessellation> TessellateSphereMap(const SphereMap& map, int num_vertices, uint64_t seed,
                                                       const SphereTessellationOptions& options) {
  if (num_vertices < 8) {
    return absl::InvalidArgumentError(absl::StrCat("a sphere tessellation needs at least 8 vertices, got ",
                                                   num_vertices));
  }
  DeterministicRandom random(seed);
  double surface_area = 0.0;
  std::vector<Vector3d> points = SampleByMappedArea(map, num_vertices, std::clamp(options.density_subdivisions, 0, 7),
                                                    random, surface_area);
  std::vector<Vector3d> mapped(num_vertices);
  auto map_all = [&] {
    for (int v = 0; v < num_vertices; ++v) mapped[v] = map(points[v]);
  };

  // Qhull is the expensive part, so it runs once for the initial connectivity. Afterwards each relaxation step
  // moves points a fraction of their spacing and flips keep the connectivity Delaunay on the surface. An
  // intermediate triangle may fold, which only perturbs the next averages. If the final mesh does not cover the
  // surface once (a fold left where the surface curves sharply at the scale of the spacing), the connectivity
  // restarts from the hull of the current points and a few more steps follow; after the last round the hull's
  // triangulation is kept, which is valid whatever the points.
  MESHAE_ASSIGN_OR_RETURN(std::vector<Face> faces, HullWithEveryPoint(map, points));
  map_all();
  FlipTowardsDelaunay(mapped, faces);
  const int iterations = std::max(0, options.relaxation_iterations);
  constexpr int kRestarts = 3, kStepsAfterRestart = 3;
  for (int round = 0; iterations > 0 && round <= kRestarts; ++round) {
    for (int it = 0; it < (round == 0 ? iterations : kStepsAfterRestart); ++it) {
      RelaxOnSurface(map, faces, points, mapped);
      FlipTowardsDelaunay(mapped, faces);
    }
    if (CoversSurfaceOnce(map, points, mapped, faces, surface_area)) break;
    MESHAE_ASSIGN_OR_RETURN(faces, HullWithEveryPoint(map, points));
    map_all();
    FlipTowardsDelaunay(mapped, faces);
  }

  SphereTessellation out;
  out.sphere_points.resize(num_vertices, 3);
  out.mesh.V.resize(num_vertices, 3);
  for (int v = 0; v < num_vertices; ++v) {
    out.sphere_points.row(v) = points[v].transpose();
    out.mesh.V.row(v) = mapped[v].transpose();
  }
  out.mesh.F.resize(static_cast<int64_t>(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f) out.mesh.F.row(f) << faces[f][0], faces[f][1], faces[f][2];
  return out;
}

}  // namespace meshae
