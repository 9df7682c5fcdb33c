// The checkpoint of a training run, shared by every trainer (the autoencoder's and the matcher's): the network's
// parameters and buffers, the Adam state, an optional weight average, and the epoch it finished, in one LibTorch
// archive `<dir>/checkpoint.pt`, written to a temporary file and renamed so that a crash leaves the previous one.
// Checkpoints are the trainer's own files (never served), so LibTorch's archive format is fine here; stored models
// use core/nn/parameter_io.h.
#pragma once

#include <string>

#include <torch/torch.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/nn/weight_average.h"

namespace meshae::nn {

inline constexpr char kCheckpointFileName[] = "checkpoint.pt";

// Internal naming the file for a write or rename that fails.
absl::Status SaveTrainingCheckpoint(const std::string& dir, torch::nn::Module& network, torch::optim::Optimizer& optimizer,
                                    const WeightAverage* average, int epoch);

// The epoch the checkpoint in `dir` finished, or 0 when there is none. FailedPrecondition naming the file when it
// does not fit `network` or `optimizer`. An average missing from the checkpoint (one written without averaging)
// restarts from the loaded weights.
absl::StatusOr<int> LoadTrainingCheckpoint(const std::string& dir, torch::nn::Module& network,
                                           torch::optim::Optimizer& optimizer, WeightAverage* average);

}  // namespace meshae::nn
