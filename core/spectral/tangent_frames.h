// Per-vertex tangent frames for DiffusionNet's gradient features (docs/design.md section 6).
//   normal n: normalised sum of the unit normals of the incident faces; vertices with no usable face (unreferenced,
//             or only degenerate faces, or normals that cancel) fall back to the area-weighted normal of the
//             one-ring, then to +z, so that every frame is orthonormal.
//   X: e_x projected into the tangent plane (e_y when |n . e_x| >= 0.9), normalised;  Y = n x X.
#pragma once

#include "core/mesh/tri_mesh.h"

namespace meshae {

struct TangentFrames {
  VertexMatrix normals;  // #V by 3
  VertexMatrix basis_x;  // #V by 3
  VertexMatrix basis_y;  // #V by 3
};

TangentFrames ComputeTangentFrames(const VertexMatrix& V, const FaceMatrix& F);

}  // namespace meshae
