// Angle statistics of a triangle mesh: the quality report of generated meshes (slivers have a tiny minimum
// angle; an equilateral triangle has 60 degrees).
#pragma once

#include <string>

#include "core/mesh/tri_mesh.h"

namespace meshae {

struct TriangleQuality {
  double min_angle_deg = 0.0;       // smallest angle of any triangle
  double mean_min_angle_deg = 0.0;  // mean over triangles of their smallest angle
  double max_angle_deg = 0.0;       // largest angle of any triangle
  double fraction_below_20deg = 0.0;  // triangles whose smallest angle is under 20 degrees
  double fraction_below_10deg = 0.0;
};

TriangleQuality MeasureTriangleQuality(const TriMesh& mesh);
std::string FormatTriangleQuality(const TriangleQuality& quality);  // one line for logs

}  // namespace meshae
