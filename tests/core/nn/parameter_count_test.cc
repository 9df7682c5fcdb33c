// The parameter counts DESIGN.md section 6 fixes: a wrong layer shape changes them.
#include <gtest/gtest.h>

#include "core/nn/diffusion_net.h"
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

}  // namespace
}  // namespace meshae::nn
