// A small software rasteriser for figures: one mesh, orthographic, z-buffered, Lambert-shaded, into an RGB image
// in memory. No display, no GPU, no OpenGL context.
//
// Camera: the view direction is set by yaw and pitch (degrees). yaw = 0, pitch = 0 is the "front" view, looking
// along -z with +y up and +x to the right; yaw = 90 is the "side" view, looking along -x (+x towards the viewer,
// -z to the right). Positive pitch tilts the view to look down from above. |pitch| must stay below 90.
// The projection fits a bounding box (the mesh's own, or a shared one so that several panels have the same
// scale) into the image with a margin, keeping the aspect ratio: the 8 corners of the box, projected, fit.
//
// Shading: two-sided Lambert (a face seen from behind is lit as if its normal faced the viewer) with an ambient
// term; smooth shading interpolates area-weighted vertex normals per pixel, flat shading uses face normals.
// Per-vertex colours are interpolated barycentrically. Supersampling renders at k times the size and averages
// k x k blocks (antialiased edges).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/mesh/normalization.h"
#include "core/mesh/tri_mesh.h"
#include "core/render/image.h"

namespace meshae {

inline constexpr int kMaxRenderSide = 8192;

enum class Shading { kFlat, kSmooth };

struct RenderOptions {
  int width = 512;
  int height = 640;
  double yaw_degrees = 0.0;    // 0 = front, 90 = side (see above)
  double pitch_degrees = 0.0;  // in (-90, 90)
  // Fit this box instead of the mesh's own bounds: panels rendered with one shared box have one scale.
  std::optional<BoundingBox> frame_box;
  double margin = 0.05;        // fraction of each image side left empty around the box, in [0, 0.45]
  Rgb background{255, 255, 255};
  Rgb default_color{190, 190, 190};  // used when no vertex colours are given
  // Towards the light, in camera coordinates (x right, y up, z towards the viewer); normalised internally.
  Eigen::Vector3d light_direction{-0.35, 0.45, 1.0};
  double ambient = 0.25;       // intensity = ambient + (1 - ambient) * max(0, n . l)
  Shading shading = Shading::kSmooth;
  // 1..4; lowered automatically so that the internal buffer stays within kMaxRenderSide^2 pixels.
  int supersampling = 2;
};

// "front" (yaw 0) or "side" (yaw 90); InvalidArgument naming the view otherwise.
absl::StatusOr<double> YawForView(const std::string& view);

// `vertex_colors`: empty (every vertex default_color) or one per vertex.
// InvalidArgument, naming the problem, for: an empty mesh; a non-finite coordinate (vertex index); a face index
// out of range (face index, value); a mesh whose every face has zero area; a box that projects to a point;
// a colour count that is not the vertex count; width/height outside 1..kMaxRenderSide; a pitch of 90 degrees or
// more, a non-finite angle, light direction or frame box, or margin/ambient/supersampling out of range.
// Individual zero-area faces are skipped (they cover no pixels).
absl::StatusOr<Image> RenderMesh(const TriMesh& mesh, const std::vector<Rgb>& vertex_colors,
                                 const RenderOptions& options = {});

}  // namespace meshae
