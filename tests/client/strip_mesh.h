// A triangle strip of n vertices (n - 2 faces, consistently oriented), shifted by `offset` along x: the small,
// valid mesh the client tests send.
#pragma once

#include "core/mesh/tri_mesh.h"

namespace meshae::client {

inline TriMesh Strip(int n, double offset = 0) {
  TriMesh mesh;
  mesh.V.resize(n, 3);
  mesh.F.resize(n - 2, 3);
  for (int i = 0; i < n; ++i) mesh.V.row(i) << i * 0.1 + offset, (i % 2) * 0.1, 0.01 * i * i;
  for (int i = 0; i + 2 < n; ++i) {
    if (i % 2 == 0) {
      mesh.F.row(i) << i, i + 1, i + 2;
    } else {
      mesh.F.row(i) << i + 1, i, i + 2;
    }
  }
  return mesh;
}

}  // namespace meshae::client
