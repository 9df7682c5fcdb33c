// The network of weights_reader_fuzz and of its valid seed (seed_writer.cc): a MeshAutoencoder as AutoencoderModel
// builds one, only tiny, so that its weights file is about 3 KB and the fuzzer reaches every entry.
#pragma once

#include "core/nn/mesh_autoencoder.h"

namespace meshae::fuzz {

inline nn::MeshAutoencoderOptions FuzzNetworkOptions() {
  nn::MeshAutoencoderOptions options;
  options.latent_features = 4;
  options.width = 4;
  options.blocks = 1;
  return options;
}

}  // namespace meshae::fuzz
