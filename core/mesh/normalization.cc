#include "core/mesh/normalization.h"

#include <cmath>

#include <Eigen/Geometry>

#include "absl/strings/str_format.h"

namespace meshae {

VertexMatrix SimilarityTransform::Apply(const VertexMatrix& V) const {
  return (V.rowwise() - center) * scale;
}

VertexMatrix SimilarityTransform::Undo(const VertexMatrix& V) const {
  return (V / scale).rowwise() + center;
}

double SurfaceArea(const TriMesh& mesh) {
  double area = 0;
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::RowVector3d a = mesh.V.row(mesh.F(f, 0));
    area += 0.5 * (mesh.V.row(mesh.F(f, 1)) - a).cross(mesh.V.row(mesh.F(f, 2)) - a).norm();
  }
  return area;
}

Eigen::RowVector3d AreaWeightedCentroid(const TriMesh& mesh) {
  Eigen::RowVector3d sum = Eigen::RowVector3d::Zero();
  double area = 0;
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::RowVector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    const double w = 0.5 * (b - a).cross(c - a).norm();
    sum += w * (a + b + c) / 3.0;
    area += w;
  }
  return area > 0 ? Eigen::RowVector3d(sum / area) : Eigen::RowVector3d(Eigen::RowVector3d::Zero());
}

absl::StatusOr<SimilarityTransform> AreaNormalization(const TriMesh& mesh) {
  const double area = SurfaceArea(mesh);
  if (!(area > 0) || !std::isfinite(area)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("cannot area-normalise a mesh of surface area %g (%d faces)", area, mesh.num_faces()));
  }
  SimilarityTransform t;
  t.center = AreaWeightedCentroid(mesh);
  t.scale = 1.0 / std::sqrt(area);
  return t;
}

absl::StatusOr<SimilarityTransform> NormalizeArea(TriMesh& mesh) {
  absl::StatusOr<SimilarityTransform> t = AreaNormalization(mesh);
  if (t.ok()) mesh.V = t->Apply(mesh.V);
  return t;
}

void BoundingBox::Extend(const VertexMatrix& V) {
  if (V.rows() == 0) return;
  min = min.cwiseMin(V.colwise().minCoeff());
  max = max.cwiseMax(V.colwise().maxCoeff());
}

BoundingBox BoundsOf(const std::vector<const VertexMatrix*>& shapes) {
  BoundingBox box;
  for (const VertexMatrix* V : shapes) box.Extend(*V);
  return box;
}

const char* BoxScalingName(BoxScaling scaling) {
  return scaling == BoxScaling::kUniform ? "uniform" : "per-axis";
}

VertexMatrix BoxNormalize(const VertexMatrix& V, const BoundingBox& box, BoxScaling scaling) {
  VertexMatrix out(V.rows(), 3);
  if (scaling == BoxScaling::kUniform) {
    const Eigen::RowVector3d centre = (box.min + box.max) / 2;
    const double half_extent = (box.max - box.min).maxCoeff() / 2;
    if (!(half_extent > 0)) {
      out.setZero();
      return out;
    }
    out = (V.rowwise() - centre) / half_extent;
    return out;
  }
  for (int c = 0; c < 3; ++c) {
    const double extent = box.max(c) - box.min(c);
    if (extent > 0) {
      out.col(c) = (2.0 * (V.col(c).array() - box.min(c)) / extent - 1.0).matrix();
    } else {
      out.col(c).setZero();
    }
  }
  return out;
}

}  // namespace meshae
