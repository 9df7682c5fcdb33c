#include "core/render/rasterizer.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include "absl/strings/str_format.h"

namespace meshae {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int64_t kMaxInternalPixels = int64_t{kMaxRenderSide} * kMaxRenderSide;

// Orthonormal camera frame: x right, y up, z towards the viewer.
struct Camera {
  Eigen::RowVector3d right, up, toward_viewer;

  Eigen::RowVector3d ToCamera(const Eigen::RowVector3d& p) const {
    return Eigen::RowVector3d(p.dot(right), p.dot(up), p.dot(toward_viewer));
  }
};

Camera MakeCamera(double yaw_degrees, double pitch_degrees) {
  const double yaw = yaw_degrees * kPi / 180.0, pitch = pitch_degrees * kPi / 180.0;
  const Eigen::RowVector3d view(-std::sin(yaw) * std::cos(pitch), -std::sin(pitch), -std::cos(yaw) * std::cos(pitch));
  Camera camera;
  camera.right = view.cross(Eigen::RowVector3d(0, 1, 0)).normalized();
  camera.up = camera.right.cross(view);
  camera.toward_viewer = -view;
  return camera;
}

absl::Status CheckOptions(const RenderOptions& o) {
  if (o.width < 1 || o.height < 1 || o.width > kMaxRenderSide || o.height > kMaxRenderSide) {
    return absl::InvalidArgumentError(
        absl::StrFormat("image size %dx%d is outside 1..%d per side", o.width, o.height, kMaxRenderSide));
  }
  if (!std::isfinite(o.yaw_degrees) || !std::isfinite(o.pitch_degrees)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("view angles must be finite, got yaw %g pitch %g", o.yaw_degrees, o.pitch_degrees));
  }
  if (std::abs(o.pitch_degrees) >= 90.0) {
    return absl::InvalidArgumentError(absl::StrFormat("pitch %g degrees is outside (-90, 90)", o.pitch_degrees));
  }
  if (!(o.margin >= 0.0 && o.margin <= 0.45)) {
    return absl::InvalidArgumentError(absl::StrFormat("margin %g is outside [0, 0.45]", o.margin));
  }
  if (!(o.ambient >= 0.0 && o.ambient <= 1.0)) {
    return absl::InvalidArgumentError(absl::StrFormat("ambient %g is outside [0, 1]", o.ambient));
  }
  if (!o.light_direction.allFinite() || o.light_direction.norm() < 1e-12) {
    return absl::InvalidArgumentError("light direction must be finite and non-zero");
  }
  if (o.supersampling < 1 || o.supersampling > 4) {
    return absl::InvalidArgumentError(absl::StrFormat("supersampling %d is outside 1..4", o.supersampling));
  }
  if (o.frame_box.has_value()) {
    const BoundingBox& box = *o.frame_box;
    if (!box.min.allFinite() || !box.max.allFinite() || !box.valid()) {
      return absl::InvalidArgumentError("frame box must be finite with min <= max");
    }
  }
  return absl::OkStatus();
}

absl::Status CheckMesh(const TriMesh& mesh, size_t num_colors) {
  if (mesh.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("cannot render an empty mesh (%d vertices, %d faces)",
                                                      mesh.num_vertices(), mesh.num_faces()));
  }
  for (int64_t v = 0; v < mesh.num_vertices(); ++v) {
    if (!mesh.V.row(v).allFinite()) {
      return absl::InvalidArgumentError(absl::StrFormat("vertex %d has a non-finite coordinate (%g, %g, %g)", v,
                                                        mesh.V(v, 0), mesh.V(v, 1), mesh.V(v, 2)));
    }
  }
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int index = mesh.F(f, k);
      if (index < 0 || index >= mesh.num_vertices()) {
        return absl::InvalidArgumentError(absl::StrFormat("face %d has vertex index %d outside [0, %d)", f, index,
                                                          mesh.num_vertices()));
      }
    }
  }
  if (num_colors != 0 && num_colors != static_cast<size_t>(mesh.num_vertices())) {
    return absl::InvalidArgumentError(absl::StrFormat("%d vertex colours given for a mesh of %d vertices",
                                                      num_colors, mesh.num_vertices()));
  }
  return absl::OkStatus();
}

BoundingBox MeshBox(const TriMesh& mesh) {
  BoundingBox box;
  box.Extend(mesh.V);
  return box;
}

}  // namespace

absl::StatusOr<double> YawForView(const std::string& view) {
  if (view == "front") return 0.0;
  if (view == "side") return 90.0;
  return absl::InvalidArgumentError(absl::StrFormat("unknown view \"%s\" (expected front or side)", view));
}

absl::StatusOr<Image> RenderMesh(const TriMesh& mesh, const std::vector<Rgb>& vertex_colors,
                                 const RenderOptions& options) {
  if (absl::Status s = CheckOptions(options); !s.ok()) return s;
  if (absl::Status s = CheckMesh(mesh, vertex_colors.size()); !s.ok()) return s;

  // Face normals (area-weighted: the unnormalised cross product) and their sum per vertex.
  const int64_t nv = mesh.num_vertices(), nf = mesh.num_faces();
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> face_normal(nf, 3);
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> vertex_normal =
      Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>::Zero(nv, 3);
  double total_area = 0.0;
  for (int64_t f = 0; f < nf; ++f) {
    const Eigen::RowVector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    const Eigen::RowVector3d n = (b - a).cross(c - a);
    face_normal.row(f) = n;
    total_area += 0.5 * n.norm();
    for (int k = 0; k < 3; ++k) vertex_normal.row(mesh.F(f, k)) += n;
  }
  if (!(total_area > 0.0) || !std::isfinite(total_area)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "mesh has no face of positive finite area (%d faces, all degenerate or overflowing)", nf));
  }

  const Camera camera = MakeCamera(options.yaw_degrees, options.pitch_degrees);
  const BoundingBox box = options.frame_box.has_value() ? *options.frame_box : MeshBox(mesh);

  // Fit the projected corners of the box.
  double x_min = std::numeric_limits<double>::infinity(), x_max = -x_min, y_min = x_min, y_max = -x_min;
  for (int corner = 0; corner < 8; ++corner) {
    const Eigen::RowVector3d p((corner & 1) ? box.max.x() : box.min.x(), (corner & 2) ? box.max.y() : box.min.y(),
                               (corner & 4) ? box.max.z() : box.min.z());
    const Eigen::RowVector3d q = camera.ToCamera(p);
    x_min = std::min(x_min, q.x());
    x_max = std::max(x_max, q.x());
    y_min = std::min(y_min, q.y());
    y_max = std::max(y_max, q.y());
  }
  const double extent_x = x_max - x_min, extent_y = y_max - y_min;
  if (!std::isfinite(extent_x) || !std::isfinite(extent_y)) {
    return absl::InvalidArgumentError("bounding box extent overflows (coordinates too large)");
  }
  const double extent = std::max(extent_x, extent_y);
  if (!(extent > 0.0) || extent < 1e-300) {
    return absl::InvalidArgumentError("bounding box projects to a single point in this view");
  }

  int ss = options.supersampling;
  while (ss > 1 && int64_t{options.width} * ss * int64_t{options.height} * ss > kMaxInternalPixels) --ss;
  const int W = options.width * ss, H = options.height * ss;
  const double usable_w = W * (1.0 - 2.0 * options.margin), usable_h = H * (1.0 - 2.0 * options.margin);
  double scale = std::numeric_limits<double>::infinity();
  if (extent_x > extent * 1e-12) scale = std::min(scale, usable_w / extent_x);
  if (extent_y > extent * 1e-12) scale = std::min(scale, usable_h / extent_y);
  const double cx = 0.5 * (x_min + x_max), cy = 0.5 * (y_min + y_max);

  // Screen positions (x right, y down, in internal pixels) and depth (larger = nearer).
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> screen(nv, 3);
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> cam_normal(nv, 3);
  for (int64_t v = 0; v < nv; ++v) {
    const Eigen::RowVector3d q = camera.ToCamera(mesh.V.row(v));
    screen(v, 0) = 0.5 * W + (q.x() - cx) * scale;
    screen(v, 1) = 0.5 * H - (q.y() - cy) * scale;
    screen(v, 2) = q.z();
    const Eigen::RowVector3d n = camera.ToCamera(vertex_normal.row(v));
    const double len = n.norm();
    cam_normal.row(v) = len > 0.0 ? Eigen::RowVector3d(n / len) : Eigen::RowVector3d::Zero();
  }
  const Eigen::Vector3d light = options.light_direction.normalized();

  std::vector<float> depth(static_cast<size_t>(W) * H, -std::numeric_limits<float>::infinity());
  Image big(W, H, options.background);
  for (int64_t f = 0; f < nf; ++f) {
    const int i0 = mesh.F(f, 0), i1 = mesh.F(f, 1), i2 = mesh.F(f, 2);
    const double x0 = screen(i0, 0), y0 = screen(i0, 1), x1 = screen(i1, 0), y1 = screen(i1, 1);
    const double x2 = screen(i2, 0), y2 = screen(i2, 1);
    const double area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0);
    if (!(std::abs(area) > 1e-12) || !std::isfinite(area)) continue;
    const double bx_min = std::max(0.0, std::floor(std::min({x0, x1, x2})));
    const double bx_max = std::min(W - 1.0, std::ceil(std::max({x0, x1, x2})));
    const double by_min = std::max(0.0, std::floor(std::min({y0, y1, y2})));
    const double by_max = std::min(H - 1.0, std::ceil(std::max({y0, y1, y2})));
    if (bx_min > bx_max || by_min > by_max) continue;

    Eigen::RowVector3d fn = camera.ToCamera(face_normal.row(f));
    fn /= fn.norm();
    const double facing = fn.z() >= 0.0 ? 1.0 : -1.0;  // two-sided: light the side that faces the viewer
    const auto color_of = [&](int v) {
      const Rgb c = vertex_colors.empty() ? options.default_color : vertex_colors[v];
      return Eigen::RowVector3d(c.r, c.g, c.b);
    };
    const Eigen::RowVector3d c0 = color_of(i0), c1 = color_of(i1), c2 = color_of(i2);

    for (int py = static_cast<int>(by_min); py <= static_cast<int>(by_max); ++py) {
      const double sy = py + 0.5;
      for (int px = static_cast<int>(bx_min); px <= static_cast<int>(bx_max); ++px) {
        const double sx = px + 0.5;
        const double b0 = ((x1 - sx) * (y2 - sy) - (x2 - sx) * (y1 - sy)) / area;
        const double b1 = ((x2 - sx) * (y0 - sy) - (x0 - sx) * (y2 - sy)) / area;
        const double b2 = 1.0 - b0 - b1;
        if (b0 < 0.0 || b1 < 0.0 || b2 < 0.0) continue;
        const float z = static_cast<float>(b0 * screen(i0, 2) + b1 * screen(i1, 2) + b2 * screen(i2, 2));
        float& zbuf = depth[static_cast<size_t>(py) * W + px];
        if (!(z > zbuf)) continue;
        zbuf = z;
        Eigen::RowVector3d n = fn;
        if (options.shading == Shading::kSmooth) {
          const Eigen::RowVector3d m = b0 * cam_normal.row(i0) + b1 * cam_normal.row(i1) + b2 * cam_normal.row(i2);
          if (m.squaredNorm() > 1e-12) n = m.normalized();
        }
        n *= facing;
        const double lambert = std::max(0.0, n.x() * light.x() + n.y() * light.y() + n.z() * light.z());
        const double intensity = options.ambient + (1.0 - options.ambient) * lambert;
        const Eigen::RowVector3d c = (b0 * c0 + b1 * c1 + b2 * c2) * intensity;
        big.set(px, py,
                Rgb{static_cast<uint8_t>(std::clamp(std::lround(c.x()), 0L, 255L)),
                    static_cast<uint8_t>(std::clamp(std::lround(c.y()), 0L, 255L)),
                    static_cast<uint8_t>(std::clamp(std::lround(c.z()), 0L, 255L))});
      }
    }
  }
  if (ss == 1) return big;

  Image out(options.width, options.height, options.background);
  const int n = ss * ss;
  for (int y = 0; y < options.height; ++y) {
    for (int x = 0; x < options.width; ++x) {
      int r = 0, g = 0, b = 0;
      for (int dy = 0; dy < ss; ++dy) {
        for (int dx = 0; dx < ss; ++dx) {
          const Rgb c = big.at(x * ss + dx, y * ss + dy);
          r += c.r;
          g += c.g;
          b += c.b;
        }
      }
      out.set(x, y, Rgb{static_cast<uint8_t>((r + n / 2) / n), static_cast<uint8_t>((g + n / 2) / n),
                        static_cast<uint8_t>((b + n / 2) / n)});
    }
  }
  return out;
}

}  // namespace meshae
