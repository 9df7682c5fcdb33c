// Small analytic meshes generated in code: test fixtures, benchmarks and examples that must not depend on data
// files. All are counter-clockwise seen from outside.
#pragma once

#include "core/mesh/tri_mesh.h"

namespace meshae {

// Unit sphere from a subdivided icosahedron: 10 * 4^s + 2 vertices (s = 5: 10242).
TriMesh MakeIcosphere(int subdivisions, double radius = 1.0);

// Flat nx by ny grid of quads split into triangles over [0, width] x [0, height] (z = 0): a disk with boundary.
TriMesh MakeGrid(int nx, int ny, double width = 1.0, double height = 1.0);

// Concatenates meshes into one with several connected components.
TriMesh ConcatenateMeshes(const TriMesh& a, const TriMesh& b);

}  // namespace meshae
