// Families of deformable genus-0 shapes for the synthetic collection (core/data/synthetic_collection.h).
//
// Every shape is the image of the unit sphere S^2 (the canonical domain) under a smooth injective map
//   g_pose = articulate_pose o radial,
// where
//  - radial(u) = R(u) u, with R a smooth maximum (fillets where parts meet) of the radial functions of a few
//    capsules and ellipsoids that all contain the origin. Each part is star-shaped about the origin, hence so is
//    their union, so `radial` is a bijection from the sphere onto a smooth surface with a body and limbs;
//  - articulate_pose moves the points of each "chain" (a worm's body, a limb, a neck) as a function of their
//    distance s along the chain's rest axis: the axis is bent, twisted and stretched into a curve by integrating
//    a rotation field, and the cross-section is scaled (tapers, flattened limbs, bulges). Points near several
//    parts are blended with smooth weights, and a chain leaves points untouched before its `free_start`, which
//    lies beyond the fillet where it joins the body, so the blend only mixes identical positions.
// A sphere point u is the same body point in every pose of a category: that is the ground truth of
// correspondences. The rest pose (all pose parameters zero) is the category's template.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace meshae {

enum class ShapeCategory {
  kWorm = 0,       // a long tapered body with a head swelling: bends in 3D along its length, twists, bulges
  kStar = 1,       // a flattened disc with five tapered, flattened arms, each bending at two joints
  kQuadruped = 2,  // a torso with four legs (hip and knee), a neck with a head, and a tail
};
constexpr int kNumShapeCategories = 3;

const char* ShapeCategoryName(ShapeCategory category);  // "worm", "star", "quadruped"
absl::StatusOr<ShapeCategory> ShapeCategoryFromName(std::string_view name);
std::vector<ShapeCategory> AllShapeCategories();

// A pose of a category: one value per name of PoseParameterNames(category). Angles in radians, stretches as
// natural logarithms, bulge positions as fractions of the chain's free length, widths in rest-pose units.
// All zeros is the rest pose; poses can be interpolated linearly.
struct ShapePose {
  ShapeCategory category = ShapeCategory::kWorm;
  std::vector<double> parameters;
};

// Names like "arm2.knee.up", "body.twist", "leg_front_left.bulge0.amplitude".
const std::vector<std::string>& PoseParameterNames(ShapeCategory category);
ShapePose RestPose(ShapeCategory category);
// Parameters drawn uniformly from the category's ranges. Bends that would fold a chain's inner side onto itself
// (curvature x cross-section radius near 1) are scaled down, so every random pose gives an injective map.
ShapePose RandomPose(ShapeCategory category, uint64_t seed);

// Evaluates g_pose. Creation precomputes the pose's bending tables (a few hundred knots per chain); Map is const
// and thread-safe.
class PosedShapeMap {
 public:
  // InvalidArgument when the parameter count does not match the category or a value is not finite.
  static absl::StatusOr<PosedShapeMap> Create(const ShapePose& pose);

  // The posed surface point of sphere point u (|u| = 1).
  Eigen::Vector3d Map(const Eigen::Vector3d& u) const;

  const ShapePose& pose() const { return pose_; }

  struct Tables;  // the integrated chains, defined in shape_families.cc

 private:
  PosedShapeMap() = default;
  ShapePose pose_;
  std::shared_ptr<const Tables> tables_;  // immutable once built: copies share it
};

// Largest (curvature x cross-section radius) over the chains of a pose: below 1 no chain folds onto itself.
double MaxBendingRatio(const ShapePose& pose);

}  // namespace meshae
