// DiffusionNet's building blocks on small generated meshes: the diffusion's limits, the gradient operators, the
// CSR gradient kernel against the COO product, gradients reaching every parameter, overfitting one mesh, and
// pooled codes that do not depend on the tessellation.
#include <cmath>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "core/mesh/normalization.h"
#include "core/mesh/primitives.h"
#include "core/nn/diffusion_net.h"
#include "core/nn/operator_tensors.h"
#include "core/spectral/mesh_operators.h"

namespace meshae::nn {
namespace {

struct Prepared {
  TriMesh mesh;
  MeshOperators ops;
  OperatorTensors tensors;
};

Prepared Prepare(TriMesh mesh, int k_eig) {
  Prepared p;
  EXPECT_TRUE(NormalizeArea(mesh).ok());
  p.mesh = std::move(mesh);
  MeshOperatorOptions options;
  options.k_eig = k_eig;
  absl::StatusOr<MeshOperators> ops = ComputeMeshOperators(p.mesh, options);
  EXPECT_TRUE(ops.ok()) << ops.status();
  p.ops = *std::move(ops);
  absl::StatusOr<OperatorTensors> t = ToOperatorTensors(p.ops, k_eig);
  EXPECT_TRUE(t.ok()) << t.status();
  p.tensors = *std::move(t);
  return p;
}

TriMesh Ellipsoid(int subdivisions) {
  TriMesh mesh = MakeIcosphere(subdivisions);
  mesh.V.col(1) *= 0.7;
  mesh.V.col(2) *= 0.5;
  return mesh;
}

const Prepared& Sphere() {
  static const Prepared* p = new Prepared(Prepare(MakeIcosphere(3), 32));  // 642 vertices
  return *p;
}

double RelativeError(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).norm().item<double>() / b.norm().item<double>();
}

TEST(LearnedTimeDiffusionTest, TinyTimeIsTheIdentityOnTheBasisSpan) {
  const OperatorTensors& ops = Sphere().tensors;
  torch::manual_seed(1);
  const torch::Tensor x = torch::mm(ops.evecs, torch::randn({ops.k(), 8}));  // in span(Phi)
  LearnedTimeDiffusion diffusion(8);
  {
    torch::NoGradGuard no_grad;
    diffusion->time.fill_(1e-8);
  }
  torch::NoGradGuard no_grad;
  EXPECT_LT(RelativeError(diffusion(x, ops), x), 1e-4);
  // Outside the span: the M-orthogonal projection Phi Phi^T M x.
  const torch::Tensor y = torch::randn({ops.num_vertices(), 8});
  const torch::Tensor projected = torch::mm(ops.evecs, torch::mm(ops.evecs.t(), ops.mass.unsqueeze(1) * y));
  EXPECT_LT(RelativeError(diffusion(y, ops), projected), 1e-4);
  EXPECT_GT(RelativeError(projected, y), 0.1);  // the projection is not the identity there
}

TEST(LearnedTimeDiffusionTest, LargeTimeTendsToTheMassWeightedMean) {
  const OperatorTensors& ops = Sphere().tensors;
  torch::manual_seed(2);
  const torch::Tensor x = torch::randn({ops.num_vertices(), 4});
  LearnedTimeDiffusion diffusion(4);
  {
    torch::NoGradGuard no_grad;
    diffusion->time.fill_(10.0);  // lambda_1 ~ 25 on an area-1 sphere: exp(-250) = 0
  }
  torch::NoGradGuard no_grad;
  const torch::Tensor out = diffusion(x, ops);
  const torch::Tensor mean = (ops.mass.unsqueeze(1) * x).sum(0) / ops.mass.sum();  // 4
  const torch::Tensor expected = mean.unsqueeze(0).expand_as(out);
  EXPECT_LT((out - expected).abs().max().item<double>(), 1e-4 * (1 + mean.abs().max().item<double>()));
  EXPECT_GT(mean.abs().max().item<double>(), 1e-3);  // a non-trivial mean
}

TEST(LearnedTimeDiffusionTest, TimeIsClampedAtTheMinimum) {
  LearnedTimeDiffusion diffusion(3);
  {
    torch::NoGradGuard no_grad;
    diffusion->time.fill_(-1.0);
  }
  const OperatorTensors& ops = Sphere().tensors;
  diffusion(torch::ones({ops.num_vertices(), 3}), ops);
  EXPECT_DOUBLE_EQ(diffusion->time.min().item<double>(), static_cast<double>(static_cast<float>(kMinDiffusionTime)));
}

TEST(GradientOperatorsTest, LinearFunctionGivesTheProjectedVector) {
  const Prepared p = Prepare(MakeIcosphere(4), 8);  // 2562 vertices
  const Eigen::Vector3d a(0.3, -1.0, 0.6);
  const Eigen::VectorXd f = p.mesh.V * a;
  const torch::Tensor g = GradientProduct(p.tensors, ToTensor(f));  // #V by 2: [gx | gy]
  const int64_t n = p.mesh.num_vertices();
  const Eigen::MatrixXd gd = ToEigen(g);
  double err = 0, norm = 0;
  for (int64_t i = 0; i < n; ++i) {
    const double ex = p.ops.frames.basis_x.row(i).dot(a), ey = p.ops.frames.basis_y.row(i).dot(a);
    err += std::pow(gd(i, 0) - ex, 2) + std::pow(gd(i, 1) - ey, 2);
    norm += ex * ex + ey * ey;
  }
  EXPECT_LT(std::sqrt(err / norm), 0.05);
}

TEST(GradientOperatorsTest, CsrKernelMatchesTheCooProductForwardAndBackward) {
  const OperatorTensors& ops = Sphere().tensors;
  torch::manual_seed(3);
  const torch::Tensor x0 = torch::randn({ops.num_vertices(), 37});
  const int64_t n = ops.num_vertices();
  const torch::Tensor w = torch::randn({n, 2 * 37});
  const torch::Tensor x1 = x0.clone().requires_grad_(true), x2 = x0.clone().requires_grad_(true);
  const torch::Tensor fast = GradientProduct(ops, x1);
  const torch::Tensor stacked = torch::mm(ops.gradients, x2);
  const torch::Tensor slow = torch::cat({stacked.narrow(0, 0, n), stacked.narrow(0, n, n)}, 1);
  ASSERT_EQ(fast.sizes(), slow.sizes());
  EXPECT_LT(RelativeError(fast, slow), 1e-5);
  (fast * w).sum().backward();
  (slow * w).sum().backward();
  EXPECT_LT(RelativeError(x1.grad(), x2.grad()), 1e-5);
}

TEST(SpatialGradientFeaturesTest, MatchesTheDesignFormulaForwardAndBackward) {
  const OperatorTensors& ops = Sphere().tensors;
  const int64_t n = ops.num_vertices();
  torch::manual_seed(8);
  SpatialGradientFeatures features(12);
  const torch::Tensor x0 = torch::randn({n, 12});
  const torch::Tensor x1 = x0.clone().requires_grad_(true), x2 = x0.clone().requires_grad_(true);
  const torch::Tensor fast = features(x1, ops);
  // docs/design.md section 6 literally: gx, gy from the COO operators, bre = Are gx - Aim gy, bim = Are gy + Aim gx.
  const torch::Tensor stacked = torch::mm(ops.gradients, x2);
  const torch::Tensor gx = stacked.narrow(0, 0, n), gy = stacked.narrow(0, n, n);
  const torch::Tensor bre = features->a_real(gx) - features->a_imag(gy);
  const torch::Tensor bim = features->a_real(gy) + features->a_imag(gx);
  const torch::Tensor slow = torch::tanh(gx * bre + gy * bim);
  EXPECT_LT(RelativeError(fast, slow), 1e-5);
  const torch::Tensor w = torch::randn({n, 12});
  (fast * w).sum().backward();
  const torch::Tensor fast_are = features->a_real->weight.grad().clone(), fast_aim = features->a_imag->weight.grad().clone();
  features->a_real->weight.grad().zero_();
  features->a_imag->weight.grad().zero_();
  (slow * w).sum().backward();
  EXPECT_LT(RelativeError(x1.grad(), x2.grad()), 1e-4);
  EXPECT_LT(RelativeError(fast_are, features->a_real->weight.grad()), 1e-4);
  EXPECT_LT(RelativeError(fast_aim, features->a_imag->weight.grad()), 1e-4);
}

TEST(DiffusionNetTest, EveryParameterReceivesAGradient) {
  const OperatorTensors& ops = Sphere().tensors;
  torch::manual_seed(4);
  DiffusionNetOptions options;
  options.width = 16;
  options.blocks = 2;
  options.out_channels = 5;
  DiffusionNet net(options);
  const torch::Tensor x = torch::randn({ops.num_vertices(), 3});
  net(x, ops).pow(2).sum().backward();
  int checked = 0;
  for (const auto& item : net->named_parameters()) {
    ASSERT_TRUE(item.value().grad().defined()) << item.key();
    EXPECT_GT(item.value().grad().abs().sum().item<double>(), 0.0) << item.key();
    EXPECT_TRUE(torch::isfinite(item.value().grad()).all().item<bool>()) << item.key();
    ++checked;
  }
  EXPECT_EQ(checked, 2 + 2 * (1 + 2 + 6) + 2);  // first, 2 x (time, Are, Aim, 3 linears), last
}

TEST(DiffusionNetTest, OverfitsOneMesh) {
  const Prepared& p = Sphere();
  torch::manual_seed(5);
  DiffusionNetOptions options;
  options.width = 32;
  options.blocks = 2;
  DiffusionNet net(options);
  const torch::Tensor xyz = ToTensor(p.mesh.V);
  // Target: xyz rotated about z by 30 degrees and scaled by 0.8.
  const double c = std::cos(M_PI / 6), s = std::sin(M_PI / 6);
  const torch::Tensor r = torch::tensor({{c, -s, 0.0}, {s, c, 0.0}, {0.0, 0.0, 1.0}}, torch::kFloat32) * 0.8;
  const torch::Tensor target = torch::mm(xyz, r.t());
  torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(3e-3));
  const double initial = torch::mse_loss(net(xyz, p.tensors), target).item<double>();
  double loss = initial;
  for (int step = 0; step < 300; ++step) {
    adam.zero_grad();
    const torch::Tensor l = torch::mse_loss(net(xyz, p.tensors), target);
    l.backward();
    adam.step();
    loss = l.item<double>();
  }
  const double variance = target.var().item<double>();
  EXPECT_LT(loss, 1e-3 * variance) << "initial " << initial;
}

TEST(DiffusionNetTest, PooledCodesDoNotDependOnTheTessellation) {
  const Prepared coarse = Prepare(Ellipsoid(3), 32), fine = Prepare(Ellipsoid(4), 32);  // 642 / 2562 vertices
  torch::manual_seed(6);
  DiffusionNetOptions options;
  options.width = 32;
  options.blocks = 2;
  options.out_channels = 8;
  DiffusionNet net(options);
  torch::NoGradGuard no_grad;
  auto pooled = [&](const Prepared& p) {
    const torch::Tensor out = net(ToTensor(p.mesh.V), p.tensors);
    return torch::mm(p.tensors.mass.unsqueeze(0), out) / p.tensors.mass.sum();  // 1 by 8
  };
  const torch::Tensor a = pooled(coarse), b = pooled(fine);
  EXPECT_LT(RelativeError(a, b), 0.1) << a << b;
  // A different shape (the sphere) gives a clearly different code: the comparison can fail.
  const torch::Tensor other = pooled(Sphere());
  EXPECT_GT(RelativeError(other, b), 2 * RelativeError(a, b));
}

TEST(OperatorTensorsTest, RefusesMoreEigenpairsThanComputed) {
  const Prepared& p = Sphere();
  EXPECT_FALSE(ToOperatorTensors(p.ops, p.ops.k() + 1).ok());
  EXPECT_FALSE(ToOperatorTensors(p.ops, 0).ok());
  EXPECT_TRUE(ToOperatorTensors(p.ops, p.ops.k()).ok());
}

TEST(OperatorTensorsTest, RefusesMissingGradients) {
  TriMesh mesh = MakeIcosphere(2);
  ASSERT_TRUE(NormalizeArea(mesh).ok());
  MeshOperatorOptions options;
  options.k_eig = 8;
  options.compute_gradients = false;
  absl::StatusOr<MeshOperators> ops = ComputeMeshOperators(mesh, options);
  ASSERT_TRUE(ops.ok());
  const absl::StatusOr<OperatorTensors> t = ToOperatorTensors(*ops, 8);
  EXPECT_EQ(t.status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(OperatorTensorsTest, LayoutsAndSizes) {
  const OperatorTensors& t = Sphere().tensors;
  const int64_t n = t.num_vertices();
  EXPECT_EQ(t.k(), 32);
  EXPECT_EQ(t.evecs.sizes(), (std::vector<int64_t>{n, 32}));
  EXPECT_EQ(t.evecs_t_mass.sizes(), (std::vector<int64_t>{32, n}));
  EXPECT_EQ(t.gradients.sizes(), (std::vector<int64_t>{2 * n, n}));
  EXPECT_EQ(t.gradient_row_offsets.size(0), n + 1);
  EXPECT_EQ(t.gradient_row_offsets[n].item<int64_t>(), t.gradient_columns.size(0));
  EXPECT_EQ(t.gradient_t_row_offsets[n].item<int64_t>(), t.gradient_t_columns.size(0));
  EXPECT_GT(t.ApproximateBytes(), static_cast<size_t>(2 * n * 32 * 4));
}

}  // namespace
}  // namespace meshae::nn
