// bfloat16 matmul precision: the setting (names, per-thread scope), the bfloat16 copies of the operators, and the
// network in bfloat16 against float32: close forward and gradients, a real difference (the products did change
// precision), dropout in the bfloat16 path, and a small network that still overfits one mesh.
#include <cmath>
#include <thread>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "core/mesh/normalization.h"
#include "core/mesh/primitives.h"
#include "core/nn/diffusion_net.h"
#include "core/nn/matmul_precision.h"
#include "core/nn/operator_tensors.h"
#include "core/spectral/mesh_operators.h"

namespace meshae::nn {
namespace {

struct Prepared {
  TriMesh mesh;
  MeshOperators ops;
};

const Prepared& Sphere() {  // 642 vertices, area-normalised, 32 eigenpairs with gradients
  static const Prepared* p = [] {
    auto* out = new Prepared;
    out->mesh = MakeIcosphere(3);
    out->mesh.V.col(1) *= 0.8;
    EXPECT_TRUE(NormalizeArea(out->mesh).ok());
    MeshOperatorOptions options;
    options.k_eig = 32;
    absl::StatusOr<MeshOperators> ops = ComputeMeshOperators(out->mesh, options);
    EXPECT_TRUE(ops.ok()) << ops.status();
    out->ops = *std::move(ops);
    return out;
  }();
  return *p;
}

OperatorTensors Tensors() {
  absl::StatusOr<OperatorTensors> t = ToOperatorTensors(Sphere().ops, 32);
  EXPECT_TRUE(t.ok()) << t.status();
  return *std::move(t);
}

double RelativeError(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).norm().item<double>() / b.norm().item<double>();
}

// A seeded DiffusionNet of the given size (xyz in, `out` channels out).
DiffusionNet SeededNet(uint64_t seed, int width, int blocks, int out = 3, bool dropout = false) {
  torch::manual_seed(seed);
  DiffusionNetOptions options;
  options.width = width;
  options.blocks = blocks;
  options.out_channels = out;
  options.dropout = dropout;
  return DiffusionNet(options);
}

TEST(MatmulPrecisionTest, NamesRoundTripAndUnknownNamesAreRefused) {
  for (MatmulPrecision p : {MatmulPrecision::kFloat32, MatmulPrecision::kBFloat16}) {
    absl::StatusOr<MatmulPrecision> parsed = ParseMatmulPrecision(MatmulPrecisionName(p));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, p);
  }
  absl::StatusOr<MatmulPrecision> bad = ParseMatmulPrecision("float16");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("float16"), std::string_view::npos);
  EXPECT_NE(bad.status().message().find("bfloat16"), std::string_view::npos);
}

TEST(MatmulPrecisionTest, ScopeOverridesOnlyTheCallingThreadAndRestores) {
  ASSERT_EQ(CurrentMatmulPrecision(), MatmulPrecision::kFloat32);  // the process default
  {
    const ScopedMatmulPrecision outer(MatmulPrecision::kBFloat16);
    EXPECT_EQ(CurrentMatmulPrecision(), MatmulPrecision::kBFloat16);
    MatmulPrecision seen_by_other = MatmulPrecision::kBFloat16;
    std::thread other([&] { seen_by_other = CurrentMatmulPrecision(); });
    other.join();
    EXPECT_EQ(seen_by_other, MatmulPrecision::kFloat32);
    {
      const ScopedMatmulPrecision inner(MatmulPrecision::kFloat32);
      EXPECT_EQ(CurrentMatmulPrecision(), MatmulPrecision::kFloat32);
    }
    EXPECT_EQ(CurrentMatmulPrecision(), MatmulPrecision::kBFloat16);
  }
  EXPECT_EQ(CurrentMatmulPrecision(), MatmulPrecision::kFloat32);
  SetDefaultMatmulPrecision(MatmulPrecision::kBFloat16);
  EXPECT_EQ(CurrentMatmulPrecision(), MatmulPrecision::kBFloat16);
  SetDefaultMatmulPrecision(MatmulPrecision::kFloat32);
}

TEST(MatmulPrecisionTest, OperatorsGetBFloat16CopiesOnlyUnderBFloat16) {
  const OperatorTensors plain = Tensors();
  EXPECT_FALSE(plain.evecs_bf16.defined());
  EXPECT_FALSE(plain.evecs_t_mass_bf16.defined());
  OperatorTensors low;
  {
    const ScopedMatmulPrecision scope(MatmulPrecision::kBFloat16);
    low = Tensors();
  }
  ASSERT_TRUE(low.evecs_bf16.defined());
  EXPECT_EQ(low.evecs_bf16.scalar_type(), torch::kBFloat16);
  EXPECT_EQ(low.evecs_t_mass_bf16.sizes(), low.evecs_t_mass.sizes());
  EXPECT_LT(RelativeError(low.evecs_bf16.to(torch::kFloat32), low.evecs), 4e-3);
  EXPECT_GT(low.ApproximateBytes(), plain.ApproximateBytes());
  OperatorTensors added = plain;
  AddBFloat16Copies(added);
  EXPECT_TRUE(torch::equal(added.evecs_bf16, low.evecs_bf16));
}

struct NetworkRun {
  torch::Tensor output;
  std::vector<torch::Tensor> gradients;
};

NetworkRun ForwardBackward(MatmulPrecision precision, bool training) {
  const ScopedMatmulPrecision scope(precision);
  const OperatorTensors ops = Tensors();
  DiffusionNet net = SeededNet(11, 32, 2, 4);
  training ? net->train() : net->eval();
  const torch::Tensor x = ToTensor(Sphere().mesh.V);
  NetworkRun run;
  run.output = net(x, ops);
  run.output.pow(2).sum().backward();
  for (const torch::Tensor& p : net->parameters()) run.gradients.push_back(p.grad().clone());
  return run;
}

TEST(MatmulPrecisionTest, BFloat16NetworkIsCloseToFloat32ButNotEqual) {
  const NetworkRun full = ForwardBackward(MatmulPrecision::kFloat32, /*training=*/true);
  const NetworkRun low = ForwardBackward(MatmulPrecision::kBFloat16, /*training=*/true);
  ASSERT_EQ(low.output.scalar_type(), torch::kFloat32);
  const double forward_error = RelativeError(low.output, full.output);
  EXPECT_GT(forward_error, 1e-5);  // the products really ran in bfloat16
  EXPECT_LT(forward_error, 2e-2);
  ASSERT_EQ(low.gradients.size(), full.gradients.size());
  for (size_t i = 0; i < full.gradients.size(); ++i) {
    const torch::Tensor& a = low.gradients[i];
    const torch::Tensor& b = full.gradients[i];
    ASSERT_EQ(a.scalar_type(), torch::kFloat32) << i;
    const double cosine = (a * b).sum().item<double>() / (a.norm().item<double>() * b.norm().item<double>() + 1e-30);
    EXPECT_GT(cosine, 0.99) << "parameter " << i;
  }
}

TEST(MatmulPrecisionTest, BFloat16InferenceMatchesAcrossCallsAndWithCastCopies) {
  // Inference with and without the precomputed bfloat16 operators: the cast-per-product path gives the same result.
  DiffusionNet net = SeededNet(12, 16, 1);
  net->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor x = ToTensor(Sphere().mesh.V);
  const OperatorTensors plain = Tensors();
  OperatorTensors with_copies = plain;
  AddBFloat16Copies(with_copies);
  const ScopedMatmulPrecision scope(MatmulPrecision::kBFloat16);
  const torch::Tensor a = net(x, plain);
  const torch::Tensor b = net(x, with_copies);
  EXPECT_TRUE(torch::equal(a, b));
}

TEST(MatmulPrecisionTest, BFloat16WithDropoutDropsInTrainingOnlyAndReachesEveryParameter) {
  const ScopedMatmulPrecision scope(MatmulPrecision::kBFloat16);
  const OperatorTensors ops = Tensors();
  DiffusionNet net = SeededNet(13, 16, 2, 3, /*dropout=*/true);
  const torch::Tensor x = ToTensor(Sphere().mesh.V);
  net->train();
  const torch::Tensor a = net(x, ops);
  const torch::Tensor b = net(x, ops);
  EXPECT_FALSE(torch::equal(a, b));  // fresh masks per call
  a.pow(2).sum().backward();
  for (const auto& item : net->named_parameters()) {
    ASSERT_TRUE(item.value().grad().defined()) << item.key();
    EXPECT_TRUE(torch::isfinite(item.value().grad()).all().item<bool>()) << item.key();
    EXPECT_GT(item.value().grad().abs().sum().item<double>(), 0.0) << item.key();
  }
  net->eval();
  torch::NoGradGuard no_grad;
  EXPECT_TRUE(torch::equal(net(x, ops), net(x, ops)));  // inference never drops
}

TEST(MatmulPrecisionTest, BFloat16NetworkOverfitsOneMesh) {
  const ScopedMatmulPrecision scope(MatmulPrecision::kBFloat16);
  const OperatorTensors ops = Tensors();
  DiffusionNet net = SeededNet(5, 32, 2);
  const torch::Tensor xyz = ToTensor(Sphere().mesh.V);
  const double c = std::cos(M_PI / 6), s = std::sin(M_PI / 6);
  const torch::Tensor r = torch::tensor({{c, -s, 0.0}, {s, c, 0.0}, {0.0, 0.0, 1.0}}, torch::kFloat32) * 0.8;
  const torch::Tensor target = torch::mm(xyz, r.t());
  torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(3e-3));
  const double initial = torch::mse_loss(net(xyz, ops), target).item<double>();
  double loss = initial;
  for (int step = 0; step < 300; ++step) {
    adam.zero_grad();
    const torch::Tensor l = torch::mse_loss(net(xyz, ops), target);
    l.backward();
    adam.step();
    loss = l.item<double>();
  }
  EXPECT_LT(loss, 1e-3 * target.var().item<double>()) << "initial " << initial;
}

}  // namespace
}  // namespace meshae::nn
