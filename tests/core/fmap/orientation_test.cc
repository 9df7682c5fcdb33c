#include "core/fmap/orientation.h"

#include <random>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "core/fmap/functional_map.h"
#include "core/spectral/descriptors.h"
#include "fmap_test_shapes.h"

namespace meshae {
namespace {

// x -> -x with each face's winding reversed, so that the normals stay outward: the mirror image as a mesh.
TriMesh Mirror(const TriMesh& mesh) {
  TriMesh m = mesh;
  m.V.col(0) *= -1;
  m.F.col(1).swap(m.F.col(2));
  return m;
}

double MaxAbsDifference(const std::vector<Eigen::MatrixXd>& a, const std::vector<Eigen::MatrixXd>& b, double sign) {
  double worst = 0;
  for (size_t i = 0; i < a.size(); ++i) worst = std::max(worst, (a[i] - sign * b[i]).cwiseAbs().maxCoeff());
  return worst;
}

double MaxAbs(const std::vector<Eigen::MatrixXd>& a) {
  double worst = 0;
  for (const Eigen::MatrixXd& o : a) worst = std::max(worst, o.cwiseAbs().maxCoeff());
  return worst;
}

struct Fixture {
  SpectralTestShape s;
  Eigen::MatrixXd basis;
  Eigen::MatrixXd functions;
};

Fixture MakeFixture() {
  Fixture f;
  f.s = MakeSpectralTestShape(RandomPose(ShapeCategory::kQuadruped, 3), 900, 1, 20);
  f.basis = f.s.ops.evecs;
  const Eigen::MatrixXd wks = WaveKernelSignature(f.s.ops.evals, f.s.ops.evecs, f.s.ops.mass).value();
  f.functions = wks(Eigen::all, std::vector<int>{5, 30, 60, 90});
  return f;
}

// The mirror image has the same intrinsic geometry (same Laplacian, basis and descriptors vertex by vertex), so
// only the operators' sign may differ, and it must: this is the whole point of the term.
TEST(OrientationOperatorsTest, MirrorImageFlipsTheSign) {
  const Fixture f = MakeFixture();
  const auto ops = OrientationOperators(f.s.shape.mesh, f.basis, f.functions).value();
  const auto mirrored = OrientationOperators(Mirror(f.s.shape.mesh), f.basis, f.functions).value();
  ASSERT_EQ(ops.size(), 4u);
  EXPECT_EQ(ops[0].rows(), 20);
  EXPECT_EQ(ops[0].cols(), 20);
  const double scale = MaxAbs(ops);
  EXPECT_GT(scale, 0);
  EXPECT_LT(MaxAbsDifference(ops, mirrored, -1), 1e-10 * scale);
}

// A rigid motion preserves orientation: the operators do not change.
TEST(OrientationOperatorsTest, RigidMotionLeavesThemUnchanged) {
  const Fixture f = MakeFixture();
  TriMesh moved = f.s.shape.mesh;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(1.1, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  moved.V = ((moved.V * R.transpose()).rowwise() + Eigen::RowVector3d(0.3, 2, -1)).eval();
  const auto ops = OrientationOperators(f.s.shape.mesh, f.basis, f.functions).value();
  const auto moved_ops = OrientationOperators(moved, f.basis, f.functions).value();
  EXPECT_LT(MaxAbsDifference(ops, moved_ops, 1), 1e-9 * MaxAbs(ops));
}

// <n x grad f, grad g> is antisymmetric in (f, g) pointwise, so in a basis containing f's own span the operator
// of f applied to f vanishes: integral of <n x grad f, grad f> = 0. With f = phi_j, O_f e_j = Phi^T W phi_j = 0.
TEST(OrientationOperatorsTest, ADescriptorIsConstantAlongItsOwnRotatedGradient) {
  const Fixture f = MakeFixture();
  const Eigen::MatrixXd f3 = f.basis.col(3);
  const auto ops = OrientationOperators(f.s.shape.mesh, f.basis, f3).value();
  EXPECT_LT(ops[0].col(3).cwiseAbs().maxCoeff(), 1e-10 * ops[0].cwiseAbs().maxCoeff());
}

// Matching a shape to its own mirror image: the vertex-identity map is orientation-reversing there, and the
// orientation term penalises it (||C O - (-O) C||, with C = I: 4 ||O||^2), while the same map to a rigidly moved
// copy (orientation-preserving) costs nothing.
TEST(OrientationOperatorsTest, PenalisesTheMapToTheMirrorImage) {
  const Fixture f = MakeFixture();
  const Eigen::MatrixXd A = f.basis.transpose() * (f.s.ops.mass.asDiagonal() * f.functions);
  TriMesh moved = f.s.shape.mesh;
  moved.V = (moved.V * Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()).toRotationMatrix().transpose()).eval();
  OperatorCommutativityTerm to_mirror, to_moved;
  to_mirror.source_operators = to_moved.source_operators =
      OrientationOperators(f.s.shape.mesh, f.basis, f.functions).value();
  to_mirror.target_operators = OrientationOperators(Mirror(f.s.shape.mesh), f.basis, f.functions).value();
  to_moved.target_operators = OrientationOperators(moved, f.basis, f.functions).value();
  to_mirror.weight = to_moved.weight = 1;
  const Eigen::VectorXd evals = f.s.ops.evals;
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(20, 20);
  const double mirror_energy = FunctionalMapEnergy(I, A, A, evals, evals, to_mirror).value();
  const double moved_energy = FunctionalMapEnergy(I, A, A, evals, evals, to_moved).value();
  EXPECT_GT(mirror_energy, 1e6 * moved_energy + 1e-12);
}

TEST(OrientationOperatorsTest, BadInputsAreInvalidArgument) {
  const Fixture f = MakeFixture();
  EXPECT_EQ(OrientationOperators(TriMesh{}, f.basis, f.functions).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(OrientationOperators(f.s.shape.mesh, f.basis.topRows(10), f.functions).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(OrientationOperators(f.s.shape.mesh, f.basis, f.functions.topRows(10)).status().code(),
            absl::StatusCode::kInvalidArgument);
  TriMesh bad = f.s.shape.mesh;
  bad.F(0, 0) = static_cast<int>(bad.V.rows());
  EXPECT_EQ(OrientationOperators(bad, f.basis, f.functions).status().code(), absl::StatusCode::kInvalidArgument);
}

// The joint solve equals the row-by-row one without operators, and minimises its energy with them.
TEST(SolveFunctionalMapWithOperatorsTest, AgreesWithRowSolveAndMinimisesTheEnergy) {
  const Fixture f = MakeFixture();
  const SpectralTestShape t = MakeSpectralTestShape(RandomPose(ShapeCategory::kQuadruped, 3), 1000, 2, 20);
  const Eigen::MatrixXd ws = WaveKernelSignature(f.s.ops.evals, f.s.ops.evecs, f.s.ops.mass).value();
  const Eigen::MatrixXd wt = WaveKernelSignature(t.ops.evals, t.ops.evecs, t.ops.mass).value();
  const Eigen::MatrixXd A = ProjectOntoBasis(f.s.ops.evecs, f.s.ops.mass, ws, 20).value();
  const Eigen::MatrixXd B = ProjectOntoBasis(t.ops.evecs, t.ops.mass, wt, 15).value();
  const Eigen::VectorXd es = f.s.ops.evals, et = t.ops.evals.head(15);
  OperatorCommutativityTerm term;
  const Eigen::MatrixXd plain = SolveFunctionalMap(A, B, es, et).value();
  EXPECT_LT((SolveFunctionalMapWithOperators(A, B, es, et, term).value() - plain).norm(), 1e-12 * plain.norm());
  term.source_operators = OrientationOperators(f.s.shape.mesh, f.s.ops.evecs, f.functions).value();
  term.target_operators =
      OrientationOperators(t.shape.mesh, t.ops.evecs.leftCols(15), wt(Eigen::all, std::vector<int>{5, 30, 60, 90}))
          .value();
  // Operators at weight 0 are no term at all.
  term.weight = 0;
  EXPECT_LT((SolveFunctionalMapWithOperators(A, B, es, et, term).value() - plain).norm(), 1e-12 * plain.norm());
  term.weight = 0.5;
  const Eigen::MatrixXd C = SolveFunctionalMapWithOperators(A, B, es, et, term).value();
  ASSERT_EQ(C.rows(), 15);
  ASSERT_EQ(C.cols(), 20);
  const double e0 = FunctionalMapEnergy(C, A, B, es, et, term).value();
  // A minimum: every small perturbation raises the energy (the energy is a convex quadratic).
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::MatrixXd D(15, 20);
    for (Eigen::Index i = 0; i < D.size(); ++i) D.data()[i] = normal(rng);
    EXPECT_GT(FunctionalMapEnergy(C + 1e-3 * D, A, B, es, et, term).value(), e0);
    EXPECT_GT(FunctionalMapEnergy(C - 1e-3 * D, A, B, es, et, term).value(), e0);
  }
  term.source_operators.pop_back();
  EXPECT_EQ(SolveFunctionalMapWithOperators(A, B, es, et, term).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace meshae
