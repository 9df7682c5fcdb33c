// Normalisations of mesh coordinates.
// - Area normalisation (before any spectral work, DESIGN.md section 2): translate by the area-weighted centroid,
//   scale by 1/sqrt(total area), so that the normalised surface has area 1. The transform is returned so that a
//   decoded mesh can be put back into the caller's frame.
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

// Maps `box` onto [-1, 1] per axis: x' = 2 (x - min) / (max - min) - 1. An axis of zero extent maps to 0.
// Per axis is what the paper's metric uses (each coordinate is scaled by the collection's own range).
VertexMatrix BoxNormalize(const VertexMatrix& V, const BoundingBox& box);

}  // namespace meshae
