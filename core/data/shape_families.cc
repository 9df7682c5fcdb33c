#include "core/data/shape_families.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "core/data/deterministic_random.h"

namespace meshae {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

// ---------------------------------------------------------------------------------------------------------------
// Body plans: the rest geometry and the articulation ranges of each category.

struct RadialPart {
  enum class Kind { kCapsule, kEllipsoid };
  Kind kind = Kind::kCapsule;
  Vector3d a = Vector3d::Zero(), b = Vector3d::Zero();  // capsule axis end points
  double radius = 0.0;                                   // capsule radius
  Vector3d semi_axes = Vector3d::Ones();                 // ellipsoid centred at the origin
  int chain = -1;                                        // the chain that moves this part; -1: static
  // Where this part's radial function comes within `blend_width` of the parts before it, the two are blended:
  // the width of the fillet where it joins them.
  double blend_width = 0.3;
};

struct JointSpec {
  std::string name;
  double center = 0.0, half_width = 0.0;  // the bend is spread over [center - half_width, center + half_width]
  double side_min = 0.0, side_max = 0.0;  // pose range, radians; positive swings the far part towards +side
  double up_min = 0.0, up_max = 0.0;      // pose range, radians; positive swings the far part towards +up
  double rest_side = 0.0, rest_up = 0.0;  // bend of the rest pose, added to the pose's angles
};

struct ChainSpec {
  std::string name;
  Vector3d origin = Vector3d::Zero();
  Vector3d axis = Vector3d::UnitZ();  // unit
  Vector3d side = Vector3d::UnitX();  // unit, perpendicular to axis; up = axis x side
  double radius = 0.0;                // rest cross-section radius of the part (for the fold guard)
  double free_start = 0.0;            // points with s below this never move (they lie in the body's fillet)
  double ramp_length = 0.0;           // modifiers fade in over [free_start, free_start + ramp_length]
  double length = 0.0;                // s of the part's tip; tables end there and are extrapolated beyond
  // Rest-pose shaping of the cross-section (applied to every pose, so it belongs to the category).
  double flatten_up = 1.0;                        // offsets along up scaled by this
  double taper_start = 1.0, taper_end = 1.0;      // offsets scaled linearly from free_start to the tip
  double rest_bulge_amplitude = 0.0, rest_bulge_center = 0.0, rest_bulge_width = 1.0;  // e.g. a head
  // Pose ranges.
  std::vector<JointSpec> joints;
  double max_twist = 0.0;        // total twist over the free length, radians (0: no twist parameter)
  double max_log_stretch = 0.0;  // (0: no stretch parameter)
  int num_bulges = 0;
  double bulge_min = 0.0, bulge_max = 0.0;              // relative radius change at the bulge centre
  double bulge_width_min = 0.0, bulge_width_max = 0.0;  // Gaussian width in rest units

  Vector3d up() const { return axis.cross(side); }
};

// Where each chain's values sit in ShapePose::parameters.
struct ChainLayout {
  int joints = 0;    // 2 per joint: side, up
  int twist = -1;
  int stretch = -1;
  int bulges = -1;   // 3 per bulge: amplitude, position, width
};

struct BodyPlan {
  ShapeCategory category = ShapeCategory::kWorm;
  std::vector<RadialPart> parts;
  std::vector<ChainSpec> chains;
  double membership_sharpness = 30.0;  // 1 / distance over which part weights cross over
  std::vector<ChainLayout> layout;
  std::vector<std::string> parameter_names;
};

// Parts per body plan: bounds the per-point scratch arrays of PosedShapeMap::Map.
constexpr size_t kMaxParts = 16;

// Bends with curvature x radius above this are scaled down by RandomPose (1 would fold the inner side).
constexpr double kMaxBendingRatio = 0.8;

void FinalizeLayout(BodyPlan& plan) {
  if (plan.parts.size() > kMaxParts) std::abort();  // a programming error in a plan below, caught by any test
  plan.layout.clear();
  plan.parameter_names.clear();
  for (const ChainSpec& chain : plan.chains) {
    ChainLayout layout;
    auto add = [&](const std::string& name) {
      plan.parameter_names.push_back(absl::StrCat(chain.name, ".", name));
      return static_cast<int>(plan.parameter_names.size()) - 1;
    };
    layout.joints = static_cast<int>(plan.parameter_names.size());
    for (const JointSpec& joint : chain.joints) {
      add(absl::StrCat(joint.name, ".side"));
      add(absl::StrCat(joint.name, ".up"));
    }
    if (chain.max_twist > 0) layout.twist = add("twist");
    if (chain.max_log_stretch > 0) layout.stretch = add("stretch");
    if (chain.num_bulges > 0) layout.bulges = static_cast<int>(plan.parameter_names.size());
    for (int b = 0; b < chain.num_bulges; ++b) {
      add(absl::StrCat("bulge", b, ".amplitude"));
      add(absl::StrCat("bulge", b, ".position"));
      add(absl::StrCat("bulge", b, ".width"));
    }
    plan.layout.push_back(layout);
  }
}

RadialPart Capsule(const Vector3d& a, const Vector3d& b, double radius, int chain, double blend_width = 0.3) {
  RadialPart part;
  part.blend_width = blend_width;
  part.kind = RadialPart::Kind::kCapsule;
  part.a = a;
  part.b = b;
  part.radius = radius;
  part.chain = chain;
  return part;
}

// A part that grows out of the origin along `tip - 0`; its chain's s is the distance from the origin.
ChainSpec LimbChain(const std::string& name, const Vector3d& tip, double radius, const Vector3d& side_hint) {
  ChainSpec chain;
  chain.name = name;
  chain.origin = Vector3d::Zero();
  chain.axis = tip.normalized();
  chain.side = (side_hint - side_hint.dot(chain.axis) * chain.axis).normalized();
  chain.radius = radius;
  chain.length = tip.norm() + radius;
  return chain;
}

BodyPlan MakeWormPlan() {
  BodyPlan plan;
  plan.category = ShapeCategory::kWorm;
  const double half_length = 2.5, radius = 0.4;
  plan.parts.push_back(Capsule({0, 0, -half_length}, {0, 0, half_length}, radius, 0));
  ChainSpec body;
  body.name = "body";
  // The chain starts at the tail tip, so the whole worm is one bending curve and s never goes negative.
  body.origin = Vector3d(0, 0, -half_length - radius);
  body.axis = Vector3d::UnitZ();
  body.side = Vector3d::UnitX();
  body.radius = radius;
  body.length = 2 * (half_length + radius);
  body.flatten_up = 0.72;  // an elliptic cross-section makes the twist visible
  body.taper_start = 0.65;  // thin tail, thick head: the two ends are distinguishable
  body.taper_end = 1.0;
  body.rest_bulge_amplitude = 0.25;
  body.rest_bulge_center = 0.86 * body.length;
  body.rest_bulge_width = 0.3;
  for (int j = 0; j < 4; ++j) {
    JointSpec joint;
    joint.name = absl::StrCat("bend", j);
    joint.center = body.length * (j + 1) / 5.0;
    joint.half_width = 0.75;
    joint.side_min = joint.up_min = -0.75;
    joint.side_max = joint.up_max = 0.75;
    body.joints.push_back(joint);
  }
  body.max_twist = 2.6;
  body.max_log_stretch = 0.1;
  body.num_bulges = 2;
  body.bulge_min = -0.2;
  body.bulge_max = 0.35;
  body.bulge_width_min = 0.2;
  body.bulge_width_max = 0.45;
  plan.chains.push_back(body);
  FinalizeLayout(plan);
  return plan;
}

BodyPlan MakeStarPlan() {
  BodyPlan plan;
  plan.category = ShapeCategory::kStar;
  RadialPart disc;
  disc.kind = RadialPart::Kind::kEllipsoid;
  disc.semi_axes = Vector3d(0.7, 0.7, 0.36);
  plan.parts.push_back(disc);
  const double arm_radius = 0.3, arm_reach = 2.0;
  for (int k = 0; k < 5; ++k) {
    const double angle = M_PI / 2 + 2 * M_PI * k / 5;  // arm 0 points along +y: the arms are not interchangeable
    const Vector3d tip = arm_reach * Vector3d(std::cos(angle), std::sin(angle), -0.08).normalized();
    plan.parts.push_back(Capsule(Vector3d::Zero(), tip, arm_radius, k));
    ChainSpec arm = LimbChain(absl::StrCat("arm", k), tip, arm_radius, Vector3d::UnitZ().cross(tip));
    arm.free_start = 0.95;
    arm.ramp_length = 0.45;  // the arm flattens gradually, not in a visible step
    arm.flatten_up = 0.68;
    arm.taper_end = 0.55;
    arm.joints = {{"base", 1.2, 0.22, -0.45, 0.45, -0.7, 0.7}, {"tip", 1.68, 0.28, -0.5, 0.5, -1.0, 1.0}};
    arm.max_twist = 0.8;
    arm.max_log_stretch = 0.12;
    arm.num_bulges = 1;
    arm.bulge_min = -0.15;
    arm.bulge_max = 0.35;
    arm.bulge_width_min = 0.12;
    arm.bulge_width_max = 0.3;
    plan.chains.push_back(arm);
  }
  FinalizeLayout(plan);
  return plan;
}

// Rest bend (side, up) that turns a chain's axis into `direction` at a joint: the rotation about
// axis x direction, expressed in the chain's frame (turning about up is a side bend, about -side an up bend).
void SetRestBend(const ChainSpec& chain, const Vector3d& direction, JointSpec& joint) {
  const Vector3d target = direction.normalized();
  const Vector3d cross = chain.axis.cross(target);
  if (cross.norm() < 1e-12) return;  // already pointing there
  const double angle = std::atan2(cross.norm(), chain.axis.dot(target));
  const Vector3d rotation_axis = cross.normalized();
  joint.rest_side = angle * rotation_axis.dot(chain.up());
  joint.rest_up = -angle * rotation_axis.dot(chain.side);
}

// A sprawling four-legged animal (think salamander). Every limb is a capsule grown from the origin, and where a
// limb meets the torso the crease must be wide open: the radial blend rounds creases in R(u), and rays from the
// origin graze a limb's sides, so a narrow V between parts stays a crease no tessellation can follow. Hence the
// legs leave the torso sideways, more than 60 degrees from its axis, with wide fillets, and the rest pose bends
// them down at the hip; the neck rises steeply and bends forward to carry the head.
BodyPlan MakeQuadrupedPlan() {
  BodyPlan plan;
  plan.category = ShapeCategory::kQuadruped;
  plan.parts.push_back(Capsule({-0.85, 0, 0}, {0.85, 0, 0}, 0.42, -1));  // torso, static

  {
    const Vector3d tip = 2.1 * Vector3d(0.6, 0, 0.8);
    const int chain = static_cast<int>(plan.chains.size());
    plan.parts.push_back(Capsule(Vector3d::Zero(), tip, 0.19, chain, /*blend_width=*/0.6));
    ChainSpec neck = LimbChain("neck", tip, 0.19, Vector3d::UnitY());
    neck.free_start = 1.1;
    neck.ramp_length = 0.15;
    neck.rest_bulge_amplitude = 0.75;  // the head
    neck.rest_bulge_center = 2.02;
    neck.rest_bulge_width = 0.22;
    JointSpec joint{"neck", 1.4, 0.28, -0.7, 0.7, -0.6, 0.6};
    SetRestBend(neck, Vector3d(0.95, 0, 0.3), joint);
    neck.joints = {joint};
    neck.max_log_stretch = 0.1;
    plan.chains.push_back(neck);
  }
  // "side" points forward, so side bends swing a leg forward or backward; knees only flex backward.
  const char* leg_names[4] = {"leg_front_left", "leg_front_right", "leg_hind_left", "leg_hind_right"};
  const double leg_x[4] = {0.55, 0.55, -0.55, -0.55};
  const double leg_y[4] = {1, -1, 1, -1};
  for (int k = 0; k < 4; ++k) {
    const Vector3d tip = 1.95 * Vector3d(leg_x[k], leg_y[k], -0.7).normalized();
    const int chain = static_cast<int>(plan.chains.size());
    plan.parts.push_back(Capsule(Vector3d::Zero(), tip, 0.17, chain, /*blend_width=*/0.55));
    ChainSpec leg = LimbChain(leg_names[k], tip, 0.17, Vector3d::UnitX());
    leg.free_start = 1.0;
    leg.ramp_length = 0.15;
    leg.taper_end = 0.85;
    JointSpec hip{"hip", 1.2, 0.2, -0.6, 0.6, -0.35, 0.35};
    SetRestBend(leg, Vector3d(0.5 * leg_x[k], 0.35 * leg_y[k], -1.0), hip);
    leg.joints = {hip, {"knee", 1.65, 0.25, -1.2, 0.0, -0.2, 0.2}};
    leg.max_log_stretch = 0.08;
    leg.num_bulges = 1;
    leg.bulge_min = -0.1;
    leg.bulge_max = 0.3;
    leg.bulge_width_min = 0.1;
    leg.bulge_width_max = 0.2;
    plan.chains.push_back(leg);
  }
  {
    const Vector3d tip(-2.35, 0, 0.45);
    const int chain = static_cast<int>(plan.chains.size());
    plan.parts.push_back(Capsule(Vector3d::Zero(), tip, 0.15, chain, /*blend_width=*/0.4));
    ChainSpec tail = LimbChain("tail", tip, 0.15, Vector3d::UnitY());
    tail.free_start = 1.5;
    tail.ramp_length = 0.15;
    tail.taper_end = 0.8;
    tail.joints = {{"base", 1.75, 0.22, -0.8, 0.8, -0.7, 0.7}, {"tip", 2.12, 0.2, -0.9, 0.9, -0.7, 0.7}};
    tail.max_log_stretch = 0.1;
    plan.chains.push_back(tail);
  }
  FinalizeLayout(plan);
  return plan;
}

const BodyPlan& PlanFor(ShapeCategory category) {
  // Built once, on first use (thread-safe static initialisation), never modified.
  static const std::array<BodyPlan, kNumShapeCategories> plans = {MakeWormPlan(), MakeStarPlan(),
                                                                   MakeQuadrupedPlan()};
  return plans[static_cast<int>(category)];
}

// ---------------------------------------------------------------------------------------------------------------
// The radial union.

// Distance along the ray t u (t >= 0) at which it leaves the capsule; the capsule contains the origin.
// The capsule is the union of balls centred on its axis: the exit is the farthest exit among the two end balls
// and the cylinder, the latter only where the exit point projects inside the axis segment.
double CapsuleExit(const Vector3d& u, const RadialPart& part) {
  double exit = 0.0;
  for (const Vector3d* c : {&part.a, &part.b}) {
    const double uc = u.dot(*c);
    const double disc = uc * uc - c->squaredNorm() + part.radius * part.radius;
    if (disc >= 0) exit = std::max(exit, uc + std::sqrt(disc));
  }
  const Vector3d ab = part.b - part.a;
  const double len = ab.norm();
  if (len > 0) {
    const Vector3d e = ab / len;
    const Vector3d u_perp = u - u.dot(e) * e;
    const Vector3d a_perp = part.a - part.a.dot(e) * e;
    const double qa = u_perp.squaredNorm();
    if (qa > 1e-15) {
      const double qb = u_perp.dot(a_perp);
      const double qc = a_perp.squaredNorm() - part.radius * part.radius;
      const double disc = qb * qb - qa * qc;
      if (disc >= 0) {
        const double t = (qb + std::sqrt(disc)) / qa;
        const double s = (t * u - part.a).dot(e);
        if (s >= 0 && s <= len) exit = std::max(exit, t);
      }
    }
  }
  return exit;
}

double EllipsoidRadius(const Vector3d& u, const Vector3d& semi_axes) {
  return 1.0 / u.cwiseQuotient(semi_axes).norm();
}

double PartRadius(const Vector3d& u, const RadialPart& part) {
  return part.kind == RadialPart::Kind::kCapsule ? CapsuleExit(u, part) : EllipsoidRadius(u, part.semi_axes);
}

// Smooth maximum of two radial functions: equal to the larger one unless they are within `width` of each other,
// where a quadratic blend (continuous slope) rounds the crease into a fillet about `width` wide. Without it, the
// V between two limbs would be a crease no tessellation can follow.
double SmoothMax(double a, double b, double width) {
  const double h = std::max(0.0, 1.0 - std::abs(a - b) / width);
  return std::max(a, b) + 0.25 * width * h * h;
}

double UnionRadius(const BodyPlan& plan, const Vector3d& u) {
  double radius = PartRadius(u, plan.parts[0]);
  for (size_t i = 1; i < plan.parts.size(); ++i) {
    radius = SmoothMax(radius, PartRadius(u, plan.parts[i]), plan.parts[i].blend_width);
  }
  return radius;
}

// Signed distance of x to a part (approximate for ellipsoids): drives the blend weights.
double PartSignedDistance(const Vector3d& x, const RadialPart& part) {
  if (part.kind == RadialPart::Kind::kEllipsoid) {
    const double r = x.norm();
    return r > 0 ? r - EllipsoidRadius(x / r, part.semi_axes) : -1.0;
  }
  const Vector3d ab = part.b - part.a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((x - part.a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (x - (part.a + t * ab)).norm() - part.radius;
}

// ---------------------------------------------------------------------------------------------------------------
// Articulation.

double SmoothStep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

// Raised cosine with unit integral on [center - half_width, center + half_width].
double Bump(double s, double center, double half_width) {
  const double x = (s - center) / half_width;
  if (x <= -1 || x >= 1) return 0.0;
  return (1 + std::cos(M_PI * x)) / (2 * half_width);
}

Matrix3d ExpRotation(const Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-15) return Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

// The values of one chain's parameters in a pose.
struct ChainPoseValues {
  std::vector<double> side, up;  // per joint
  double twist = 0.0, log_stretch = 0.0;
  std::vector<std::array<double, 3>> bulges;  // amplitude, position, width
};

ChainPoseValues ChainValues(const BodyPlan& plan, int c, const std::vector<double>& params) {
  const ChainSpec& spec = plan.chains[c];
  const ChainLayout& layout = plan.layout[c];
  ChainPoseValues v;
  for (size_t j = 0; j < spec.joints.size(); ++j) {
    v.side.push_back(params[layout.joints + 2 * j]);
    v.up.push_back(params[layout.joints + 2 * j + 1]);
  }
  if (layout.twist >= 0) v.twist = params[layout.twist];
  if (layout.stretch >= 0) v.log_stretch = params[layout.stretch];
  for (int b = 0; b < spec.num_bulges; ++b) {
    v.bulges.push_back({params[layout.bulges + 3 * b], params[layout.bulges + 3 * b + 1],
                        params[layout.bulges + 3 * b + 2]});
  }
  return v;
}

// A chain integrated for one pose: at knots s_i = i ds, the frame Q_i (columns: bent side, up, axis) and centre
// C_i of the deformed axis; on each interval the local rotation rate and the stretch; at knots the cross-section
// scales.
struct ChainTable {
  const ChainSpec* spec = nullptr;
  Vector3d up = Vector3d::Zero();
  double ds = 0.0;
  int intervals = 0;
  std::vector<Matrix3d> frame;
  std::vector<Vector3d> center;
  std::vector<Vector3d> rate;     // local frame, per interval
  std::vector<double> stretch;    // per interval
  std::vector<double> scale_side, scale_up;  // per knot

  Vector3d Apply(const Vector3d& x) const;
};

ChainTable BuildChainTable(const ChainSpec& spec, const ChainPoseValues& pose) {
  ChainTable table;
  table.spec = &spec;
  table.up = spec.up();
  table.intervals = std::max(16, static_cast<int>(std::ceil(spec.length / 0.01)));
  table.ds = spec.length / table.intervals;
  const int n = table.intervals;
  const double free_length = spec.length - spec.free_start;
  auto ramp = [&](double s) {
    if (spec.ramp_length <= 0) return s >= spec.free_start ? 1.0 : 0.0;
    return SmoothStep((s - spec.free_start) / spec.ramp_length);
  };
  // Total twist spread over the ramped free length: the integral of the ramp is free_length - ramp_length / 2.
  const double twist_rate = pose.twist / (free_length - 0.5 * spec.ramp_length);

  table.scale_side.resize(n + 1);
  table.scale_up.resize(n + 1);
  for (int i = 0; i <= n; ++i) {
    const double s = i * table.ds;
    const double r = ramp(s);
    const double along = std::clamp((s - spec.free_start) / free_length, 0.0, 1.0);
    const double taper = spec.taper_start + (spec.taper_end - spec.taper_start) * along;
    const double head_x = (s - spec.rest_bulge_center) / spec.rest_bulge_width;
    double scale = 1.0 + r * (taper - 1.0 + spec.rest_bulge_amplitude * std::exp(-head_x * head_x));
    double bulge = 1.0;
    for (const auto& [amplitude, position, width] : pose.bulges) {
      if (width <= 0 || amplitude == 0) continue;  // rest pose: no bulge
      const double x = (s - (spec.free_start + position * free_length)) / width;
      bulge += amplitude * std::exp(-x * x);
    }
    scale *= 1.0 + r * (bulge - 1.0);
    table.scale_side[i] = scale;
    table.scale_up[i] = scale * (1.0 + r * (spec.flatten_up - 1.0));
  }

  table.frame.resize(n + 1);
  table.center.resize(n + 1);
  table.rate.resize(n);
  table.stretch.resize(n);
  table.frame[0].col(0) = spec.side;
  table.frame[0].col(1) = table.up;
  table.frame[0].col(2) = spec.axis;
  table.center[0] = spec.origin;
  for (int i = 0; i < n; ++i) {
    const double s = (i + 0.5) * table.ds;
    double side_rate = 0.0, up_rate = 0.0;
    for (size_t j = 0; j < spec.joints.size(); ++j) {
      const double bump = Bump(s, spec.joints[j].center, spec.joints[j].half_width);
      side_rate += (spec.joints[j].rest_side + pose.side[j]) * bump;
      up_rate += (spec.joints[j].rest_up + pose.up[j]) * bump;
    }
    // In the local frame (side, up, axis): turning about up moves the axis towards +side, turning about -side
    // moves it towards +up, turning about the axis twists.
    table.rate[i] = Vector3d(-up_rate, side_rate, twist_rate * ramp(s));
    table.stretch[i] = std::exp(pose.log_stretch * ramp(s));
    table.frame[i + 1] = table.frame[i] * ExpRotation(table.rate[i] * table.ds);
    table.center[i + 1] =
        table.center[i] + table.stretch[i] * table.ds * 0.5 * (table.frame[i].col(2) + table.frame[i + 1].col(2));
  }
  return table;
}

Vector3d ChainTable::Apply(const Vector3d& x) const {
  const Vector3d rel = x - spec->origin;
  const double s = rel.dot(spec->axis);
  if (s <= 0) return x;
  const double offset_side = rel.dot(spec->side), offset_up = rel.dot(up);
  Matrix3d q;
  Vector3d c;
  double scale_s, scale_u;
  if (s >= intervals * ds) {  // beyond the tip knot: continue straight
    q = frame[intervals];
    c = center[intervals] + stretch[intervals - 1] * (s - intervals * ds) * q.col(2);
    scale_s = scale_side[intervals];
    scale_u = scale_up[intervals];
  } else {
    const int i = std::min(intervals - 1, static_cast<int>(s / ds));
    const double h = s - i * ds, f = h / ds;
    q = frame[i] * ExpRotation(rate[i] * h);
    c = center[i] + stretch[i] * h * 0.5 * (frame[i].col(2) + q.col(2));
    scale_s = (1 - f) * scale_side[i] + f * scale_side[i + 1];
    scale_u = (1 - f) * scale_up[i] + f * scale_up[i + 1];
  }
  return c + q.col(0) * (scale_s * offset_side) + q.col(1) * (scale_u * offset_up);
}

}  // namespace

struct PosedShapeMap::Tables {
  const BodyPlan* plan = nullptr;
  std::vector<ChainTable> chains;
};

const char* ShapeCategoryName(ShapeCategory category) {
  switch (category) {
    case ShapeCategory::kWorm: return "worm";
    case ShapeCategory::kStar: return "star";
    case ShapeCategory::kQuadruped: return "quadruped";
  }
  return "unknown";
}

absl::StatusOr<ShapeCategory> ShapeCategoryFromName(std::string_view name) {
  for (ShapeCategory category : AllShapeCategories()) {
    if (name == ShapeCategoryName(category)) return category;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("unknown shape category '", std::string(name), "' (known: worm, star, quadruped)"));
}

std::vector<ShapeCategory> AllShapeCategories() {
  return {ShapeCategory::kWorm, ShapeCategory::kStar, ShapeCategory::kQuadruped};
}

const std::vector<std::string>& PoseParameterNames(ShapeCategory category) {
  return PlanFor(category).parameter_names;
}

ShapePose RestPose(ShapeCategory category) {
  return ShapePose{category, std::vector<double>(PlanFor(category).parameter_names.size(), 0.0)};
}

namespace {

// Largest curvature x cross-section radius along one chain. Turning about up bends the axis towards side, where
// the cross-section reaches radius * scale_side; turning about side bends it towards up.
double ChainBendingRatio(const ChainSpec& spec, const ChainPoseValues& values) {
  const ChainTable table = BuildChainTable(spec, values);
  double worst = 0.0;
  for (int i = 0; i < table.intervals; ++i) {
    const double side = std::abs(table.rate[i].y()) * spec.radius * table.scale_side[i];
    const double up = std::abs(table.rate[i].x()) * spec.radius * table.scale_up[i];
    worst = std::max(worst, std::hypot(side, up));
  }
  return worst;
}

}  // namespace

double MaxBendingRatio(const ShapePose& pose) {
  const BodyPlan& plan = PlanFor(pose.category);
  if (pose.parameters.size() != plan.parameter_names.size()) return 0.0;
  double worst = 0.0;
  for (size_t c = 0; c < plan.chains.size(); ++c) {
    worst = std::max(worst, ChainBendingRatio(plan.chains[c], ChainValues(plan, static_cast<int>(c), pose.parameters)));
  }
  return worst;
}

ShapePose RandomPose(ShapeCategory category, uint64_t seed) {
  const BodyPlan& plan = PlanFor(category);
  DeterministicRandom random(seed);
  ShapePose pose = RestPose(category);
  std::vector<double>& p = pose.parameters;
  for (size_t c = 0; c < plan.chains.size(); ++c) {
    const ChainSpec& spec = plan.chains[c];
    const ChainLayout& layout = plan.layout[c];
    for (size_t j = 0; j < spec.joints.size(); ++j) {
      p[layout.joints + 2 * j] = random.Uniform(spec.joints[j].side_min, spec.joints[j].side_max);
      p[layout.joints + 2 * j + 1] = random.Uniform(spec.joints[j].up_min, spec.joints[j].up_max);
    }
    if (layout.twist >= 0) p[layout.twist] = random.Uniform(-spec.max_twist, spec.max_twist);
    if (layout.stretch >= 0) p[layout.stretch] = random.Uniform(-spec.max_log_stretch, spec.max_log_stretch);
    for (int b = 0; b < spec.num_bulges; ++b) {
      p[layout.bulges + 3 * b] = random.Uniform(spec.bulge_min, spec.bulge_max);
      p[layout.bulges + 3 * b + 1] = random.Uniform(0.15, 0.85);
      p[layout.bulges + 3 * b + 2] = random.Uniform(spec.bulge_width_min, spec.bulge_width_max);
    }
    // The fold guard: if the chain bends too sharply, its pose angles (not the rest bends) shrink by the largest
    // factor that keeps curvature x radius under the limit. The ratio is convex in the factor (a maximum of norms
    // of affine functions) and under the limit at 0, the rest pose, so bisection finds that factor.
    const ChainPoseValues drawn = ChainValues(plan, static_cast<int>(c), p);
    auto ratio_at = [&](double factor) {
      ChainPoseValues scaled = drawn;
      for (double& angle : scaled.side) angle *= factor;
      for (double& angle : scaled.up) angle *= factor;
      return ChainBendingRatio(spec, scaled);
    };
    if (ratio_at(1.0) > kMaxBendingRatio) {
      double lo = 0.0, hi = 1.0;
      for (int iteration = 0; iteration < 30; ++iteration) {
        const double mid = 0.5 * (lo + hi);
        (ratio_at(mid) > kMaxBendingRatio ? hi : lo) = mid;
      }
      for (size_t k = 0; k < 2 * spec.joints.size(); ++k) p[layout.joints + k] *= lo;
    }
  }
  return pose;
}

absl::StatusOr<PosedShapeMap> PosedShapeMap::Create(const ShapePose& pose) {
  const BodyPlan& plan = PlanFor(pose.category);
  if (pose.parameters.size() != plan.parameter_names.size()) {
    return absl::InvalidArgumentError(absl::StrCat("a ", ShapeCategoryName(pose.category), " pose has ",
                                                   plan.parameter_names.size(), " parameters, got ",
                                                   pose.parameters.size()));
  }
  for (size_t i = 0; i < pose.parameters.size(); ++i) {
    if (!std::isfinite(pose.parameters[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat("pose parameter ", plan.parameter_names[i], " is not finite: ", pose.parameters[i]));
    }
  }
  auto tables = std::make_shared<Tables>();
  tables->plan = &plan;
  for (size_t c = 0; c < plan.chains.size(); ++c) {
    tables->chains.push_back(
        BuildChainTable(plan.chains[c], ChainValues(plan, static_cast<int>(c), pose.parameters)));
  }
  PosedShapeMap map;
  map.pose_ = pose;
  map.tables_ = std::move(tables);
  return map;
}

Vector3d PosedShapeMap::Map(const Vector3d& u) const {
  const BodyPlan& plan = *tables_->plan;
  const Vector3d x = UnionRadius(plan, u) * u;
  const int n = static_cast<int>(plan.parts.size());
  if (n == 1) {
    const int chain = plan.parts[0].chain;
    return chain < 0 ? x : tables_->chains[chain].Apply(x);
  }
  // Soft assignment of x to the parts: weights exp(-sharpness * signed distance), relative to the nearest part.
  std::array<double, kMaxParts> distance;
  double nearest = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    distance[i] = PartSignedDistance(x, plan.parts[i]);
    nearest = std::min(nearest, distance[i]);
  }
  Vector3d sum = Vector3d::Zero();
  double weight_sum = 0.0;
  for (int i = 0; i < n; ++i) {
    const double w = std::exp(-plan.membership_sharpness * (distance[i] - nearest));
    if (w < 1e-12) continue;
    const int chain = plan.parts[i].chain;
    sum += w * (chain < 0 ? x : tables_->chains[chain].Apply(x));
    weight_sum += w;
  }
  return sum / weight_sum;
}

}  // namespace meshae
