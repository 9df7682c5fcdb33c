#include "core/nn/mesh_autoencoder.h"

namespace meshae::nn {

MeshAutoencoderImpl::MeshAutoencoderImpl(const MeshAutoencoderOptions& options) : options_(options) {
  DiffusionNetOptions enc;
  enc.in_channels = 3;
  enc.out_channels = options.xyz_in_code ? options.latent_features - 3 : options.latent_features;
  enc.width = options.width;
  enc.blocks = options.blocks;
  enc.dropout = options.dropout;
  enc.dropout_probability = options.dropout_probability;
  DiffusionNetOptions dec = enc;
  dec.in_channels = options.latent_features + 3;
  dec.out_channels = 3;
  encoder = register_module("encoder", DiffusionNet(enc));
  decoder = register_module("decoder", DiffusionNet(dec));
}

torch::Tensor MeshAutoencoderImpl::Encode(const torch::Tensor& xyz, const OperatorTensors& ops,
                                          const torch::Tensor& pool) {
  const torch::Tensor features = encoder(xyz, ops);  // #V by F (F - 3 with xyz_in_code)
  if (!options_.xyz_in_code) return torch::mm(pool, features);
  return torch::mm(pool, torch::cat({features, xyz.to(features.scalar_type())}, 1));
}

torch::Tensor MeshAutoencoderImpl::Decode(const torch::Tensor& z, const TemplateTensors& target) {
  const torch::Tensor unpooled = torch::mm(target.unpool, z);  // #V_t by F
  return decoder(torch::cat({unpooled, target.xyz}, 1), target.ops);
}

}  // namespace meshae::nn
