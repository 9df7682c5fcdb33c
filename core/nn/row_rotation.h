// The rotation augmentation both trainers use (the autoencoder's and the matcher's `augment_rotation_axis`).
#pragma once

#include <torch/torch.h>

namespace meshae::nn {

// The rotation by `angle` about coordinate axis `axis` (0 x, 1 y, 2 z), transposed, for row vectors:
// rotated = xyz.mm(RowRotation(...)).
torch::Tensor RowRotation(int axis, double angle, const torch::TensorOptions& options);

}  // namespace meshae::nn
