#include "core/data/triangle_quality.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "absl/strings/str_format.h"

namespace meshae {

TriangleQuality MeasureTriangleQuality(const TriMesh& mesh) {
  TriangleQuality q;
  if (mesh.num_faces() == 0) return q;
  q.min_angle_deg = 180.0;
  double sum_min = 0.0;
  int64_t below20 = 0, below10 = 0;
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    double smallest = 180.0, largest = 0.0;
    for (int c = 0; c < 3; ++c) {
      const Eigen::Vector3d apex = mesh.V.row(mesh.F(f, c)).transpose();
      const Eigen::Vector3d a = mesh.V.row(mesh.F(f, (c + 1) % 3)).transpose() - apex;
      const Eigen::Vector3d b = mesh.V.row(mesh.F(f, (c + 2) % 3)).transpose() - apex;
      const double angle = std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
      smallest = std::min(smallest, angle);
      largest = std::max(largest, angle);
    }
    q.min_angle_deg = std::min(q.min_angle_deg, smallest);
    q.max_angle_deg = std::max(q.max_angle_deg, largest);
    sum_min += smallest;
    below20 += smallest < 20.0;
    below10 += smallest < 10.0;
  }
  const double n = static_cast<double>(mesh.num_faces());
  q.mean_min_angle_deg = sum_min / n;
  q.fraction_below_20deg = below20 / n;
  q.fraction_below_10deg = below10 / n;
  return q;
}

std::string FormatTriangleQuality(const TriangleQuality& q) {
  return absl::StrFormat("min angle %.1f deg, mean min angle %.1f deg, max angle %.1f deg, %.2f%% < 20 deg, "
                         "%.2f%% < 10 deg",
                         q.min_angle_deg, q.mean_min_angle_deg, q.max_angle_deg, 100 * q.fraction_below_20deg,
                         100 * q.fraction_below_10deg);
}

}  // namespace meshae
