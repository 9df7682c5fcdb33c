// Fuzz target: the weights file of a stored autoencoder (core/nn/parameter_io.h, LoadParameters; what
// AutoencoderModel::LoadWeights calls on its network), loaded into the tiny MeshAutoencoder of fuzz/fuzz_network.h.
// Accepted bytes must leave a module whose own serialisation loads back.
#include <cstddef>
#include <cstdint>
#include <string>

#include <torch/torch.h>

#include "absl/strings/str_cat.h"
#include "core/nn/mesh_autoencoder.h"
#include "core/nn/parameter_io.h"
#include "fuzz/fuzz_check.h"
#include "fuzz/fuzz_network.h"

namespace {

meshae::nn::MeshAutoencoder* network = nullptr;

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  torch::set_num_threads(1);  // a few KB of tensors: threads would only add noise to the timings
  network = new meshae::nn::MeshAutoencoder(meshae::fuzz::FuzzNetworkOptions());
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using meshae::fuzz::FuzzCheck;
  try {
    const absl::Status loaded = meshae::nn::LoadParameters(**network, meshae::fuzz::AsBytes(data, size));
    if (!loaded.ok()) return 0;
    const std::string bytes = meshae::nn::SerializeParameters(**network);
    const absl::Status again = meshae::nn::LoadParameters(**network, bytes);
    FuzzCheck(again.ok(), absl::StrCat("weights written after an accepted load do not load: ", again.ToString()));
  } catch (const std::exception& e) {
    // LoadParameters promises a status; a LibTorch exception escaping it is a bug (the target would die of it
    // anyway, but this names it).
    meshae::fuzz::FuzzFail(absl::StrCat("exception from the weights reader: ", e.what()));
  }
  return 0;
}
