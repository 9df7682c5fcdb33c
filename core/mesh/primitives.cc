#include "core/mesh/primitives.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace meshae {

TriMesh MakeIcosphere(int subdivisions, double radius) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::RowVector3d> verts = {
      {-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
      {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& v : verts) v.normalize();
  std::vector<std::array<int, 3>> faces = {
      {0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
      {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  for (int s = 0; s < subdivisions; ++s) {
    std::unordered_map<uint64_t, int> midpoint;
    auto mid = [&](int a, int b) {
      const uint64_t key = (static_cast<uint64_t>(std::min(a, b)) << 32) | static_cast<uint32_t>(std::max(a, b));
      auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      verts.push_back((verts[a] + verts[b]).normalized());
      const int id = static_cast<int>(verts.size()) - 1;
      midpoint.emplace(key, id);
      return id;
    };
    std::vector<std::array<int, 3>> next;
    next.reserve(faces.size() * 4);
    for (const auto& f : faces) {
      const int ab = mid(f[0], f[1]), bc = mid(f[1], f[2]), ca = mid(f[2], f[0]);
      next.push_back({f[0], ab, ca});
      next.push_back({f[1], bc, ab});
      next.push_back({f[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    faces.swap(next);
  }
  TriMesh mesh;
  mesh.V.resize(static_cast<int64_t>(verts.size()), 3);
  for (size_t i = 0; i < verts.size(); ++i) mesh.V.row(i) = radius * verts[i];
  mesh.F.resize(static_cast<int64_t>(faces.size()), 3);
  for (size_t i = 0; i < faces.size(); ++i) mesh.F.row(i) << faces[i][0], faces[i][1], faces[i][2];
  return mesh;
}

TriMesh MakeGrid(int nx, int ny, double width, double height) {
  TriMesh mesh;
  mesh.V.resize(static_cast<int64_t>(nx + 1) * (ny + 1), 3);
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) mesh.V.row(j * (nx + 1) + i) << width * i / nx, height * j / ny, 0.0;
  mesh.F.resize(static_cast<int64_t>(2) * nx * ny, 3);
  int64_t f = 0;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const int v00 = j * (nx + 1) + i, v10 = v00 + 1, v01 = v00 + nx + 1, v11 = v01 + 1;
      mesh.F.row(f++) << v00, v10, v11;
      mesh.F.row(f++) << v00, v11, v01;
    }
  }
  return mesh;
}

TriMesh ConcatenateMeshes(const TriMesh& a, const TriMesh& b) {
  TriMesh out;
  out.V.resize(a.V.rows() + b.V.rows(), 3);
  out.V << a.V, b.V;
  out.F.resize(a.F.rows() + b.F.rows(), 3);
  out.F.topRows(a.F.rows()) = a.F;
  out.F.bottomRows(b.F.rows()) = b.F.array() + static_cast<int>(a.V.rows());
  return out;
}

}  // namespace meshae
