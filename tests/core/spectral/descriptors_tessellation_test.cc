// HKS and WKS depend on the surface, not on its mesh: the same synthetic pose tessellated twice, independently,
// must give close descriptors at corresponding points.
#include <gtest/gtest.h>

#include "core/data/synthetic_collection.h"
#include "core/mesh/normalization.h"
#include "core/spectral/descriptors.h"
#include "core/spectral/mesh_operators.h"

namespace meshae {
namespace {

struct Described {
  TriMesh mesh;
  Eigen::MatrixXd hks, wks;
};

Described Describe(const ShapePose& pose, int vertices, uint64_t seed) {
  Described d;
  d.mesh = GenerateSyntheticShape(pose, vertices, seed).value().mesh;
  EXPECT_TRUE(NormalizeArea(d.mesh).ok());
  MeshOperatorOptions options;
  options.k_eig = 50;
  options.compute_gradients = false;
  const MeshOperators ops = ComputeMeshOperators(d.mesh, options).value();
  d.hks = HeatKernelSignature(ops.evals, ops.evecs, ops.mass).value();
  d.wks = WaveKernelSignature(ops.evals, ops.evecs, ops.mass).value();
  return d;
}

// Mean over the vertices of `a` of |desc_a(v) - desc_b(nearest vertex of b)| / mean |desc_a(v)|, and the same for
// a fixed "wrong" pairing (vertex v against the nearest vertex to a far point) as the scale of a real difference.
struct Discrepancy {
  double matched = 0, mismatched = 0;
};

Discrepancy Compare(const Described& a, const Described& b, const Eigen::MatrixXd& da, const Eigen::MatrixXd& db) {
  Discrepancy out;
  double norm = 0;
  const int64_t n = a.mesh.num_vertices();
  for (int64_t v = 0; v < n; ++v) {
    Eigen::Index nearest, opposite;
    (b.mesh.V.rowwise() - a.mesh.V.row(v)).rowwise().squaredNorm().minCoeff(&nearest);
    (b.mesh.V.rowwise() + a.mesh.V.row(v)).rowwise().squaredNorm().minCoeff(&opposite);  // near -x: elsewhere
    out.matched += (da.row(v) - db.row(nearest)).norm();
    out.mismatched += (da.row(v) - db.row(opposite)).norm();
    norm += da.row(v).norm();
  }
  out.matched /= norm;
  out.mismatched /= norm;
  return out;
}

class TessellationInvarianceTest : public ::testing::TestWithParam<ShapeCategory> {};

TEST_P(TessellationInvarianceTest, TwoTessellationsOfOnePoseHaveCloseDescriptors) {
  const ShapePose pose = RandomPose(GetParam(), 42);
  const Described a = Describe(pose, 2500, 1), b = Describe(pose, 3300, 2);
  ASSERT_NE(a.mesh.num_vertices(), b.mesh.num_vertices());
  const Discrepancy hks = Compare(a, b, a.hks, b.hks), wks = Compare(a, b, a.wks, b.wks);
  EXPECT_LT(hks.matched, 0.05) << "HKS";
  EXPECT_LT(wks.matched, 0.08) << "WKS";
  EXPECT_LT(hks.matched, 0.15 * hks.mismatched) << "HKS";
  EXPECT_LT(wks.matched, 0.15 * wks.mismatched) << "WKS";
  std::printf("%s: HKS %.3f (vs %.3f elsewhere), WKS %.3f (vs %.3f)\n", ShapeCategoryName(GetParam()), hks.matched,
              hks.mismatched, wks.matched, wks.mismatched);
}

INSTANTIATE_TEST_SUITE_P(Categories, TessellationInvarianceTest,
                         ::testing::Values(ShapeCategory::kWorm, ShapeCategory::kStar, ShapeCategory::kQuadruped),
                         [](const ::testing::TestParamInfo<ShapeCategory>& info) {
                           return std::string(ShapeCategoryName(info.param));
                         });

}  // namespace
}  // namespace meshae
