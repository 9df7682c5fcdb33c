// A module's parameters (and buffers) in meshae's own binary form: the weights file of a stored model.
//
// Why not torch::save/torch::load: a model store is read by a long-running server from files that may be
// corrupt or hostile, and LibTorch's archive reader is a zip + pickle parser that is not hardened for that. This
// format is a flat list checked entry by entry against the module it is loaded into (names, shapes, finiteness),
// read with bounds checks (core/common/binary_io.h), and it reloads bit for bit.
//   "MESHAEW1", u64 count, then per tensor: string name, u64 ndim, i64 dims[ndim], f32 data (row-major).
#pragma once

#include <string>
#include <string_view>

#include <torch/torch.h>

#include "absl/status/status.h"

namespace meshae::nn {

std::string SerializeParameters(const torch::nn::Module& module);

// Copies the stored values into `module`'s parameters and buffers. DataLoss for truncated or garbage bytes;
// InvalidArgument naming the tensor for a missing, extra or differently shaped entry, or non-finite values.
// `module` is unchanged on any error.
absl::Status LoadParameters(torch::nn::Module& module, std::string_view bytes);

}  // namespace meshae::nn
