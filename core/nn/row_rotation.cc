#include "core/nn/row_rotation.h"

#include <cmath>

namespace meshae::nn {

torch::Tensor RowRotation(int axis, double angle, const torch::TensorOptions& options) {
  const double c = std::cos(angle), s = std::sin(angle);
  const int a = (axis + 1) % 3, b = (axis + 2) % 3;  // the plane the rotation turns
  torch::Tensor r = torch::eye(3, torch::TensorOptions().dtype(torch::kFloat64));
  r[a][a] = c;
  r[a][b] = s;
  r[b][a] = -s;
  r[b][b] = c;
  return r.to(options);
}

}  // namespace meshae::nn
