// The parameter counts docs/design.md section 6 fixes: a wrong layer shape changes them.
#include <gtest/gtest.h>

#include "core/nn/diffusion_net.h"
#include "core/nn/fast_dropout.h"
#include "core/nn/mesh_autoencoder.h"

namespace meshae::nn {
namespace {

TEST(ParameterCountTest, OneBlockOfWidth128) {
  DiffusionNetBlock block(128, /*dropout=*/false, 0.5);
  EXPECT_EQ(CountParameters(*block), 115200);
}

TEST(ParameterCountTest, DropoutAddsNoParameters) {
  DiffusionNetBlock block(128, /*dropout=*/true, 0.5);
  EXPECT_EQ(CountParameters(*block), 115200);
}

TEST(ParameterCountTest, FaustAutoencoder) {
  MeshAutoencoderOptions options;
  options.latent_features = 22;
  MeshAutoencoder model(options);
  EXPECT_EQ(CountParameters(*model->encoder), 464150);
  EXPECT_EQ(CountParameters(*model->decoder), 464515);
  EXPECT_EQ(CountParameters(*model), 928665);
}

// Carrying the input's xyz in the code removes the encoder's last 3 output columns (C weights + 1 bias each).
TEST(ParameterCountTest, FaustAutoencoderWithXyzInCode) {
  MeshAutoencoderOptions options;
  options.latent_features = 22;
  options.xyz_in_code = true;
  MeshAutoencoder model(options);
  EXPECT_EQ(CountParameters(*model->encoder), 464150 - 3 * 129);
  EXPECT_EQ(CountParameters(*model->decoder), 464515);
}

// The autoencoder's dropout probability reaches every dropout layer of both networks (2 per block).
TEST(ParameterCountTest, AutoencoderDropoutLayersUseTheConfiguredProbability) {
  MeshAutoencoderOptions options;
  options.latent_features = 4;
  options.width = 8;
  options.blocks = 2;
  options.dropout = true;
  options.dropout_probability = 0.2;
  MeshAutoencoder model(options);
  int layers = 0;
  for (const std::shared_ptr<torch::nn::Module>& m : model->modules(/*include_self=*/false)) {
    if (const auto* dropout = m->as<FastDropoutImpl>()) {
      EXPECT_DOUBLE_EQ(dropout->probability(), 0.2);
      ++layers;
    }
  }
  EXPECT_EQ(layers, 2 * 2 * 2);
}

}  // namespace
}  // namespace meshae::nn
