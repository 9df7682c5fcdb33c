// Normalisations of mesh coordinates.
// - Area normalisation (before any spectral work, docs/design.md section 2): translate by the area-weighted
//   centroid, scale by 1/sqrt(total area), so that the normalised surface has area 1. The transform is returned so
//   that a decoded mesh can be put back into the caller's frame.
// - Box normalisation (the paper's reconstruction metric): map a per-category bounding box onto [-1, 1]^3.
#pragma once

#include <limits>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/mesh/tri_mesh.h"

namespace meshae {

// normalised = (x - center) * scale; original = normalised / scale + center.
struct SimilarityTransform {
  Eigen::RowVector3d center = Eigen::RowVector3d::Zero();
  double scale = 1.0;

  VertexMatrix Apply(const VertexMatrix& V) const;
  VertexMatrix Undo(const VertexMatrix& V) const;
};

double SurfaceArea(const TriMesh& mesh);
Eigen::RowVector3d AreaWeightedCentroid(const TriMesh& mesh);  // centroid of the surface, not of the vertices

// FailedPrecondition-free: InvalidArgument when the surface has zero (or non-finite) area.
absl::StatusOr<SimilarityTransform> AreaNormalization(const TriMesh& mesh);
// Applies AreaNormalization in place and returns the transform it removed.
absl::StatusOr<SimilarityTransform> NormalizeArea(TriMesh& mesh);

struct BoundingBox {
  Eigen::RowVector3d min = Eigen::RowVector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::RowVector3d max = Eigen::RowVector3d::Constant(-std::numeric_limits<double>::infinity());

  void Extend(const VertexMatrix& V);
  bool valid() const { return (max.array() >= min.array()).all(); }
};

BoundingBox BoundsOf(const std::vector<const VertexMatrix*>& shapes);

// How a box is mapped onto [-1, 1].
//   kUniform  x' = (x - centre) / h, h the largest half-extent of the box: one scale for all axes, so shapes keep
//             their proportions and the longest axis spans [-1, 1]. The default: the paper's metric box, and the
//             reading under which its FAUST figures are reachable at all (measured: per axis, even a shape's own
//             48-eigenvector projection on FAUST_r scores well above them, uniform about at them;
//             docs/benchmarks.md, "Linear spectral codec").
//   kPerAxis  x' = 2 (x - min) / (max - min) - 1 per axis: every axis spans [-1, 1] (stretches flat axes).
// An axis of zero extent maps to 0 (per axis), a box of zero extent maps everything to 0.
enum class BoxScaling { kUniform, kPerAxis };
const char* BoxScalingName(BoxScaling scaling);  // "uniform", "per-axis"

VertexMatrix BoxNormalize(const VertexMatrix& V, const BoundingBox& box, BoxScaling scaling = BoxScaling::kUniform);

}  // namespace meshae
