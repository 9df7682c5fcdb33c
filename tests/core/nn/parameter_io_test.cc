// The weights file (core/nn/parameter_io.h): bit-identical round trips, and every kind of bad input refused with
// the module left unchanged. Also the autoencoder's Encode/Decode shapes for both pooling configurations.
#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "core/fmap/spectral_pooling.h"
#include "core/mesh/normalization.h"
#include "core/mesh/primitives.h"
#include "core/nn/diffusion_net.h"
#include "core/nn/mesh_autoencoder.h"
#include "core/nn/operator_tensors.h"
#include "core/nn/parameter_io.h"
#include "core/spectral/mesh_operators.h"

namespace meshae::nn {
namespace {

DiffusionNet SmallNet(int width, int blocks, uint64_t seed) {
  torch::manual_seed(seed);
  DiffusionNetOptions options;
  options.width = width;
  options.blocks = blocks;
  return DiffusionNet(options);
}

bool SameParameters(const torch::nn::Module& a, const torch::nn::Module& b) {
  const auto pa = a.named_parameters(), pb = b.named_parameters();
  if (pa.size() != pb.size()) return false;
  for (const auto& item : pa) {
    const torch::Tensor* other = pb.find(item.key());
    if (!other || !torch::equal(item.value(), *other)) return false;
  }
  return true;
}

TEST(ParameterIoTest, RoundTripIsBitIdentical) {
  DiffusionNet a = SmallNet(8, 2, 1), b = SmallNet(8, 2, 2);
  ASSERT_FALSE(SameParameters(*a, *b));
  {
    torch::NoGradGuard no_grad;
    a->blocks[1]->diffusion->time.fill_(0.37f);
  }
  const std::string bytes = SerializeParameters(*a);
  ASSERT_TRUE(LoadParameters(*b, bytes).ok());
  EXPECT_TRUE(SameParameters(*a, *b));
  EXPECT_EQ(SerializeParameters(*b), bytes);
  EXPECT_EQ(bytes.substr(0, 8), "MESHAEW1");
}

TEST(ParameterIoTest, NamesFollowTheWeightsFormat) {
  DiffusionNet net = SmallNet(4, 2, 1);
  const auto named = net->named_parameters();
  for (const char* name : {"first.weight", "first.bias", "block0.diffusion.time", "block1.gradient_features.a_real.weight",
                           "block1.gradient_features.a_imag.weight", "block0.mlp.0.weight", "block0.mlp.4.bias",
                           "last.weight", "last.bias"}) {
    EXPECT_NE(named.find(name), nullptr) << name;
  }
}

class ParameterIoRefusalTest : public ::testing::Test {
 protected:
  void ExpectRefusedAndUnchanged(const std::string& bytes, absl::StatusCode code) {
    const std::string before = SerializeParameters(*target_);
    const absl::Status s = LoadParameters(*target_, bytes);
    EXPECT_EQ(s.code(), code) << s;
    EXPECT_EQ(SerializeParameters(*target_), before);
  }
  DiffusionNet source_ = SmallNet(8, 2, 1);
  DiffusionNet target_ = SmallNet(8, 2, 2);
};

TEST_F(ParameterIoRefusalTest, TruncatedBytes) {
  const std::string bytes = SerializeParameters(*source_);
  for (size_t keep : {size_t{0}, size_t{5}, size_t{8}, size_t{12}, bytes.size() / 2, bytes.size() - 1}) {
    ExpectRefusedAndUnchanged(bytes.substr(0, keep), absl::StatusCode::kDataLoss);
  }
}

TEST_F(ParameterIoRefusalTest, WrongMagic) {
  std::string bytes = SerializeParameters(*source_);
  bytes[7] = '2';
  ExpectRefusedAndUnchanged(bytes, absl::StatusCode::kDataLoss);
}

TEST_F(ParameterIoRefusalTest, RenamedTensor) {
  std::string bytes = SerializeParameters(*source_);
  const size_t at = bytes.find("last.weight");
  ASSERT_NE(at, std::string::npos);
  bytes[at] = 'L';
  ExpectRefusedAndUnchanged(bytes, absl::StatusCode::kInvalidArgument);
}

TEST_F(ParameterIoRefusalTest, MissingAndExtraTensors) {
  ExpectRefusedAndUnchanged(SerializeParameters(*SmallNet(8, 1, 3)), absl::StatusCode::kInvalidArgument);
  ExpectRefusedAndUnchanged(SerializeParameters(*SmallNet(8, 3, 3)), absl::StatusCode::kInvalidArgument);
}

TEST_F(ParameterIoRefusalTest, WrongShape) {
  ExpectRefusedAndUnchanged(SerializeParameters(*SmallNet(4, 2, 3)), absl::StatusCode::kInvalidArgument);
}

TEST_F(ParameterIoRefusalTest, NonFiniteValues) {
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    DiffusionNet poisoned = SmallNet(8, 2, 1);
    {
      torch::NoGradGuard no_grad;
      poisoned->blocks[1]->mlp->parameters()[2].view(-1)[3] = bad;
    }
    ExpectRefusedAndUnchanged(SerializeParameters(*poisoned), absl::StatusCode::kInvalidArgument);
  }
}

TEST(MeshAutoencoderTest, EncodeDecodeShapesForSpectralAndGlobalPooling) {
  TriMesh mesh = MakeIcosphere(2);  // 162 vertices
  ASSERT_TRUE(NormalizeArea(mesh).ok());
  MeshOperatorOptions op_options;
  op_options.k_eig = 16;
  absl::StatusOr<MeshOperators> ops = ComputeMeshOperators(mesh, op_options);
  ASSERT_TRUE(ops.ok());
  absl::StatusOr<OperatorTensors> tensors = ToOperatorTensors(*ops, 16);
  ASSERT_TRUE(tensors.ok());
  const int64_t n = mesh.num_vertices();
  const int k1 = 6, k2 = 4, features = 5;

  torch::manual_seed(7);
  MeshAutoencoderOptions options;
  options.latent_features = features;
  options.width = 8;
  options.blocks = 1;
  MeshAutoencoder model(options);
  const torch::Tensor xyz = ToTensor(mesh.V);

  // Spectral: Ytilde = the first k2 columns of the identity.
  const Eigen::MatrixXd ytilde = Eigen::MatrixXd::Identity(k1, k2);
  absl::StatusOr<Eigen::MatrixXd> pool = SpectralPoolingMatrix(ops->evecs, ops->mass, ytilde, k1);
  ASSERT_TRUE(pool.ok()) << pool.status();
  const torch::Tensor z = model->Encode(xyz, *tensors, ToTensor(*pool));
  EXPECT_EQ(z.sizes(), (std::vector<int64_t>{k2, features}));
  TemplateTensors target{*tensors, xyz, ToTensor(ops->evecs.leftCols(k1) * ytilde)};
  EXPECT_EQ(model->Decode(z, target).sizes(), (std::vector<int64_t>{n, 3}));

  // Global: the mass-weighted mean and ones.
  const torch::Tensor global = tensors->mass.unsqueeze(0) / tensors->mass.sum();
  const torch::Tensor zg = model->Encode(xyz, *tensors, global);
  EXPECT_EQ(zg.sizes(), (std::vector<int64_t>{1, features}));
  TemplateTensors global_target{*tensors, xyz, torch::ones({n, 1})};
  const torch::Tensor decoded = model->Decode(zg, global_target);
  EXPECT_EQ(decoded.sizes(), (std::vector<int64_t>{n, 3}));
  EXPECT_TRUE(torch::isfinite(decoded).all().item<bool>());
}

}  // namespace
}  // namespace meshae::nn
