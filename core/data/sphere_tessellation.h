// Tessellation of a surface given as a smooth injective map g of the unit sphere (the canonical domain).
//
// 1. Sample: points drawn on the sphere with density proportional to the area element of g (estimated on an
//    icosphere), stratified so that the sample has no large holes.
// 2. Triangulate: the convex hull of points on a sphere (Qhull) is their spherical Delaunay triangulation, so every
//    hull facet is a triangle and together they form a genus-0 triangulation, whatever the sample.
// 3. Flip: g stretches the sphere unevenly, so sphere-Delaunay triangles can be slivers on the surface; edge flips
//    towards the surface's own Delaunay criterion fix that without changing the topology.
// 4. Relax: a few Lloyd-like steps measured on the surface (each point moves to the area-weighted mean of its
//    triangles' centroids, pulled back to the sphere through g's Jacobian), each followed by flips.
// 5. Check: if the result does not cover the surface exactly once (a fold where the surface curves sharply at the
//    scale of the spacing), the connectivity restarts from the hull of the current points and steps 3-4 repeat
//    briefly; the last resort is the hull's triangulation, flipped, which is valid for any points.
// The result is a closed, manifold, single-component mesh whose vertices carry their exact canonical sphere points.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/mesh/tri_mesh.h"

namespace meshae {

using SphereMap = std::function<Eigen::Vector3d(const Eigen::Vector3d&)>;

struct SphereTessellationOptions {
  // Lloyd-like relaxation steps on the surface; 0 keeps the random sample as drawn (and its hull, flipped).
  int relaxation_iterations = 8;
  // Icosphere level (10 * 4^s + 2 vertices) on which the area element of the map is estimated for sampling.
  int density_subdivisions = 5;
};

struct SphereTessellation {
  TriMesh mesh;                // vertices g(u), faces counter-clockwise seen from outside
  VertexMatrix sphere_points;  // #V by 3: the canonical point u of every vertex (unit length)
};

// InvalidArgument for fewer than 8 vertices; Internal if Qhull fails or the relaxation cannot keep every point
// on the hull (points that nearly coincide), which well-spaced samples never trigger.
absl::StatusOr<SphereTessellation> TessellateSphereMap(const SphereMap& map, int num_vertices, uint64_t seed,
                                                       const SphereTessellationOptions& options = {});

// Building blocks, exposed for tests.

// Triangles of the convex hull of points on the unit sphere, counter-clockwise seen from outside. A point that is
// not a hull vertex (a near-duplicate) is simply in no triangle.
absl::StatusOr<std::vector<std::array<int, 3>>> SphereHullTriangles(const std::vector<Eigen::Vector3d>& points);

// Flips edges of a closed manifold triangulation until every edge is Delaunay on the surface spanned by
// `positions` (the two angles opposite an edge sum to at most pi), skipping flips that would duplicate an edge or
// fold the two triangles over each other. Returns the number of flips.
int FlipTowardsDelaunay(const std::vector<Eigen::Vector3d>& positions, std::vector<std::array<int, 3>>& faces);

}  // namespace meshae
