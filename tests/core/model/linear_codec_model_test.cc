// LinearCodecModel on a hand-made basis: one ellipsoid template (an icosphere stretched to distinct axes, so that
// its low Laplacian eigenvalues are simple), Ytilde = the first k2 columns of the k1 identity. Then
//   - the template's own shape basis (identity pull-back) is Ytilde, its code is the first k2 rows of
//     Phi^T M V, the template decoder returns V, and the plain decoder Phi[:, :k2] Phi[:, :k2]^T M V;
//   - a vertex-permuted copy of the template, through its permutation, encodes to the template's own code;
// plus the argument errors and the box-normalised error metric on hand-computed cases.
#include "core/model/linear_codec_model.h"

#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "core/mesh/normalization.h"
#include "core/mesh/primitives.h"
#include "core/model/saved_basis.h"
#include "core/spectral/mesh_operators.h"

namespace meshae {
namespace {

constexpr int kK1 = 12;
constexpr int kK2 = 10;

TriMesh Ellipsoid() {
  TriMesh mesh = MakeIcosphere(2);
  mesh.V.col(1) *= 1.35;
  mesh.V.col(2) *= 1.8;
  return mesh;
}

MeshOperators Operators(const TriMesh& mesh) {
  MeshOperatorOptions options;
  options.k_eig = 16;
  options.compute_gradients = false;
  return ComputeMeshOperators(mesh, options).value();
}

std::shared_ptr<const SavedBasis> MakeBasis() {
  auto basis = std::make_shared<SavedBasis>();
  basis->config.k1 = kK1;
  basis->config.k2 = kK2;
  BasisTemplate t;
  t.category = "ellipsoid";
  t.shape_name = "ellipsoid_000";
  TriMesh mesh = Ellipsoid();
  t.metric_box.Extend(mesh.V);
  t.normalization = NormalizeArea(mesh).value();
  t.operators = Operators(mesh);
  t.mesh = std::move(mesh);
  t.Ytilde = Eigen::MatrixXd::Identity(kK1, kK2);
  basis->limit_eigenvalues = t.operators.evals.head(kK2);
  basis->limit_eigenvalues[0] = 0;
  basis->templates.push_back(std::move(t));
  EXPECT_TRUE(CheckSavedBasis(*basis).ok()) << CheckSavedBasis(*basis);
  return basis;
}

std::vector<int> Identity(int64_t n) {
  std::vector<int> map(n);
  std::iota(map.begin(), map.end(), 0);
  return map;
}

double MaxAbs(const Eigen::MatrixXd& a) { return a.cwiseAbs().maxCoeff(); }

class LinearCodecModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    basis_ = MakeBasis();
    plain_ = std::make_unique<LinearCodecModel>(LinearCodecModel::Create(basis_, CodecDetail::kNone).value());
    detailed_ =
        std::make_unique<LinearCodecModel>(LinearCodecModel::Create(basis_, CodecDetail::kTemplate).value());
  }
  const BasisTemplate& tmpl() const { return basis_->templates[0]; }

  std::shared_ptr<const SavedBasis> basis_;
  std::unique_ptr<LinearCodecModel> plain_, detailed_;
};

TEST_F(LinearCodecModelTest, CreateReportsItsShape) {
  EXPECT_EQ(plain_->num_templates(), 1);
  EXPECT_EQ(plain_->detail(), CodecDetail::kNone);
  EXPECT_EQ(detailed_->detail(), CodecDetail::kTemplate);
  EXPECT_EQ(&plain_->basis(), basis_.get());
}

TEST_F(LinearCodecModelTest, CreateRefusesMissingOrInvalidBasis) {
  EXPECT_EQ(LinearCodecModel::Create(nullptr, CodecDetail::kNone).status().code(),
            absl::StatusCode::kInvalidArgument);
  auto bad = std::make_shared<SavedBasis>(*basis_);
  bad->templates[0].Ytilde = Eigen::MatrixXd::Identity(kK1, kK2 - 1);
  EXPECT_EQ(LinearCodecModel::Create(bad, CodecDetail::kNone).status().code(), absl::StatusCode::kInvalidArgument);
  auto empty = std::make_shared<SavedBasis>(*basis_);
  empty->templates.clear();
  EXPECT_EQ(LinearCodecModel::Create(empty, CodecDetail::kTemplate).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(LinearCodecModelTest, TemplateThroughIdentityMap) {
  const MeshOperators& ops = tmpl().operators;
  const VertexMatrix& V = tmpl().mesh.V;
  // C = Phi^T M Phi = I, so the template's shape basis is its Ytilde.
  absl::StatusOr<Eigen::MatrixXd> Ys = plain_->ShapeBasis(0, ops, Identity(V.rows()));
  ASSERT_TRUE(Ys.ok()) << Ys.status();
  EXPECT_LE(MaxAbs(*Ys - tmpl().Ytilde), 1e-10);

  // Ytilde = [I; 0] has pseudo-inverse [I 0]: z = the first k2 rows of Phi^T M V.
  const Eigen::MatrixXd Phi = ops.evecs.leftCols(kK2);
  const Eigen::MatrixXd coefficients = Phi.transpose() * ops.mass.asDiagonal() * V;
  absl::StatusOr<Eigen::MatrixXd> z = plain_->Encode(ops, *Ys, V);
  ASSERT_TRUE(z.ok()) << z.status();
  ASSERT_EQ(z->rows(), kK2);
  ASSERT_EQ(z->cols(), 3);
  EXPECT_LE(MaxAbs(*z - coefficients), 1e-10);
  // Encoding does not depend on the decoder variant.
  EXPECT_LE(MaxAbs(detailed_->Encode(ops, *Ys, V).value() - *z), 1e-14);

  absl::StatusOr<VertexMatrix> exact = detailed_->Decode(0, *z);
  ASSERT_TRUE(exact.ok()) << exact.status();
  EXPECT_LE(MaxAbs(*exact - V), 1e-10);

  absl::StatusOr<VertexMatrix> projected = plain_->Decode(0, *z);
  ASSERT_TRUE(projected.ok()) << projected.status();
  const Eigen::MatrixXd expected = Phi * coefficients;
  EXPECT_LE(MaxAbs(*projected - expected), 1e-10);
  // A projection: it is not V (the ellipsoid has detail beyond 10 eigenfunctions), and projecting again changes
  // nothing.
  EXPECT_GT(MaxAbs(*projected - V), 1e-6);
  const Eigen::MatrixXd z2 = plain_->Encode(ops, *Ys, *projected).value();
  EXPECT_LE(MaxAbs(z2 - *z), 1e-10);
}

// Shape vertex i is template vertex p[i] (faces renumbered): its own operators, and the pull-back p. The map C_ts
// is orthogonal (the same spectrum, eigenvectors up to sign), so the shape encodes to the template's own code.
TEST_F(LinearCodecModelTest, PermutedTemplateEncodesToTheTemplateCode) {
  const TriMesh& t = tmpl().mesh;
  const int64_t n = t.num_vertices();
  std::vector<int> p = Identity(n);
  std::mt19937 rng(7);
  std::shuffle(p.begin(), p.end(), rng);
  std::vector<int> inverse(n);
  for (int64_t i = 0; i < n; ++i) inverse[p[i]] = static_cast<int>(i);
  TriMesh shape = t;
  for (int64_t i = 0; i < n; ++i) shape.V.row(i) = t.V.row(p[i]);
  for (int64_t f = 0; f < t.F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) shape.F(f, c) = inverse[t.F(f, c)];
  }
  const MeshOperators shape_ops = Operators(shape);

  absl::StatusOr<Eigen::MatrixXd> Ys = plain_->ShapeBasis(0, shape_ops, p);
  ASSERT_TRUE(Ys.ok()) << Ys.status();
  // Ys = C Ytilde = the first k2 columns of C: orthonormal columns.
  EXPECT_LE(MaxAbs(Ys->transpose() * *Ys - Eigen::MatrixXd::Identity(kK2, kK2)), 1e-6);

  const Eigen::MatrixXd z_shape = plain_->Encode(shape_ops, *Ys, shape.V).value();
  const Eigen::MatrixXd z_template =
      plain_->Encode(tmpl().operators, plain_->ShapeBasis(0, tmpl().operators, Identity(n)).value(), t.V).value();
  EXPECT_LE(MaxAbs(z_shape - z_template), 1e-6);
  EXPECT_LE(MaxAbs(detailed_->Decode(0, z_shape).value() - t.V), 1e-6);
}

TEST_F(LinearCodecModelTest, ShapeBasisRefusesBadMapsAndTemplates) {
  const MeshOperators& ops = tmpl().operators;
  const int64_t n = tmpl().mesh.num_vertices();
  std::vector<int> shorter = Identity(n - 1);
  EXPECT_EQ(plain_->ShapeBasis(0, ops, shorter).status().code(), absl::StatusCode::kInvalidArgument);
  std::vector<int> outside = Identity(n);
  outside[3] = static_cast<int>(n);
  EXPECT_EQ(plain_->ShapeBasis(0, ops, outside).status().code(), absl::StatusCode::kInvalidArgument);
  outside[3] = -1;
  EXPECT_EQ(plain_->ShapeBasis(0, ops, outside).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(plain_->ShapeBasis(1, ops, Identity(n)).status().code(), absl::StatusCode::kOutOfRange);
  EXPECT_EQ(plain_->ShapeBasis(-1, ops, Identity(n)).status().code(), absl::StatusCode::kOutOfRange);
}

TEST_F(LinearCodecModelTest, EncodeRefusesMismatchedInputs) {
  const MeshOperators& ops = tmpl().operators;
  const VertexMatrix& V = tmpl().mesh.V;
  const Eigen::MatrixXd Ys = tmpl().Ytilde;
  EXPECT_EQ(plain_->Encode(ops, Ys, V.topRows(V.rows() - 1)).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(plain_->Encode(ops, Eigen::MatrixXd::Identity(kK1, kK2 - 1), V).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(plain_->Encode(ops, Eigen::MatrixXd::Identity(kK1 + 1, kK2), V).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(LinearCodecModelTest, DecodeRefusesBadCodes) {
  for (const LinearCodecModel* model : {plain_.get(), detailed_.get()}) {
    EXPECT_TRUE(model->Decode(0, Eigen::MatrixXd::Zero(kK2, 3)).ok());
    EXPECT_EQ(model->Decode(0, Eigen::MatrixXd::Zero(kK2 - 1, 3)).status().code(),
              absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(model->Decode(0, Eigen::MatrixXd::Zero(kK2, 2)).status().code(), absl::StatusCode::kInvalidArgument);
    Eigen::MatrixXd nan = Eigen::MatrixXd::Zero(kK2, 3);
    nan(2, 1) = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(model->Decode(0, nan).status().code(), absl::StatusCode::kInvalidArgument);
    Eigen::MatrixXd inf = Eigen::MatrixXd::Zero(kK2, 3);
    inf(0, 0) = std::numeric_limits<double>::infinity();
    EXPECT_EQ(model->Decode(0, inf).status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(model->Decode(1, Eigen::MatrixXd::Zero(kK2, 3)).status().code(), absl::StatusCode::kOutOfRange);
  }
}

// Box [0,4] x [0,2] x [0,2]: centre (2,1,1); uniform scale 1/2 (largest half-extent 2); per axis 2/4, 2/2, 2/2.
TEST(BoxNormalizedSquaredErrorTest, HandComputedValues) {
  BoundingBox box;
  VertexMatrix corners(2, 3);
  corners << 0, 0, 0, 4, 2, 2;
  box.Extend(corners);
  VertexMatrix truth(2, 3);
  truth << 1, 1, 1, 3, 0.5, 2;
  VertexMatrix reconstruction = truth;
  reconstruction(0, 0) += 1;  // x offset 1
  reconstruction(1, 1) += 2;  // y offset 2

  const ReconstructionError same = BoxNormalizedSquaredError(truth, truth, box).value();
  EXPECT_EQ(same.sum, 0);
  EXPECT_EQ(same.per_vertex, 0);
  EXPECT_EQ(same.vertices, 2);

  const ReconstructionError uniform = BoxNormalizedSquaredError(reconstruction, truth, box).value();
  EXPECT_NEAR(uniform.sum, 0.5 * 0.5 + 1.0 * 1.0, 1e-14);
  EXPECT_NEAR(uniform.per_vertex, uniform.sum / 2, 1e-14);
  EXPECT_EQ(uniform.vertices, 2);

  const ReconstructionError per_axis =
      BoxNormalizedSquaredError(reconstruction, truth, box, BoxScaling::kPerAxis).value();
  EXPECT_NEAR(per_axis.sum, 0.5 * 0.5 + 2.0 * 2.0, 1e-14);

  // Translation of both inputs together changes nothing; scaling the box by s scales the error by 1/s^2.
  BoundingBox big;
  big.Extend(corners * 3);
  const ReconstructionError scaled = BoxNormalizedSquaredError(reconstruction, truth, big).value();
  EXPECT_NEAR(scaled.sum, uniform.sum / 9, 1e-14);
}

TEST(BoxNormalizedSquaredErrorTest, RefusesBadInputs) {
  BoundingBox box;
  VertexMatrix corners(2, 3);
  corners << 0, 0, 0, 1, 1, 1;
  box.Extend(corners);
  VertexMatrix three = VertexMatrix::Zero(3, 3);
  EXPECT_EQ(BoxNormalizedSquaredError(three, corners, box).status().code(), absl::StatusCode::kInvalidArgument);
  VertexMatrix none(0, 3);
  EXPECT_EQ(BoxNormalizedSquaredError(none, none, box).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(BoxNormalizedSquaredError(corners, corners, BoundingBox{}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace meshae
