#include "core/nn/operator_tensors.h"

#include <vector>

#include "absl/strings/str_cat.h"

namespace meshae::nn {

size_t OperatorTensors::ApproximateBytes() const {
  size_t bytes = 0;
  for (const torch::Tensor* t : {&mass, &evals, &evecs, &evecs_t_mass}) {
    if (t->defined()) bytes += t->numel() * t->element_size();
  }
  if (gradients.defined()) bytes += gradients._nnz() * (2 * sizeof(int64_t) + sizeof(float));
  return bytes;
}

torch::Tensor ToTensor(const Eigen::MatrixXd& m, torch::Device device) {
  using RowMajorF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const RowMajorF f = m.cast<float>();
  torch::Tensor t = torch::empty({m.rows(), m.cols()}, torch::kFloat32);
  std::copy(f.data(), f.data() + f.size(), t.data_ptr<float>());
  return t.to(device);
}

Eigen::MatrixXd ToEigen(const torch::Tensor& tensor) {
  torch::Tensor t = tensor.detach().to(torch::kCPU, torch::kFloat64).contiguous();
  if (t.dim() == 1) t = t.unsqueeze(1);
  using RowMajorD = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  return Eigen::Map<const RowMajorD>(t.data_ptr<double>(), t.size(0), t.size(1));
}

absl::StatusOr<OperatorTensors> ToOperatorTensors(const MeshOperators& ops, int k_eig, torch::Device device) {
  const int64_t n = ops.num_vertices();
  if (n < 1) return absl::InvalidArgumentError("operators: no vertices");
  if (k_eig < 1 || k_eig > ops.k()) {
    return absl::InvalidArgumentError(
        absl::StrCat("operators: DiffusionNet needs ", k_eig, " eigenpairs, the operators have ", ops.k()));
  }
  if (ops.evecs.rows() != n || ops.grad_x.rows() != n || ops.grad_x.cols() != n || ops.grad_y.rows() != n ||
      ops.grad_y.cols() != n) {
    return absl::InvalidArgumentError(
        "operators: gradient operators missing or of the wrong size (computed without compute_gradients?)");
  }
  if (!ops.mass.allFinite() || !ops.evals.allFinite() || !ops.evecs.leftCols(k_eig).allFinite()) {
    return absl::InvalidArgumentError("operators: non-finite mass or eigenpairs");
  }

  OperatorTensors t;
  t.mass = ToTensor(ops.mass, device).reshape({n});
  t.evals = ToTensor(ops.evals.head(k_eig).cwiseMax(0.0), device).reshape({k_eig});
  const Eigen::MatrixXd evecs = ops.evecs.leftCols(k_eig);
  t.evecs = ToTensor(evecs, device);
  t.evecs_t_mass = ToTensor((evecs.array().colwise() * ops.mass.array()).matrix().transpose(), device);

  // Stack gradX over gradY as COO (row, col, value).
  const int64_t nnz = ops.grad_x.nonZeros() + ops.grad_y.nonZeros();
  std::vector<int64_t> rows, cols;
  std::vector<float> values;
  rows.reserve(nnz);
  cols.reserve(nnz);
  values.reserve(nnz);
  for (int which = 0; which < 2; ++which) {
    const SparseMatrixD& g = which == 0 ? ops.grad_x : ops.grad_y;
    for (int outer = 0; outer < g.outerSize(); ++outer) {
      for (SparseMatrixD::InnerIterator it(g, outer); it; ++it) {
        if (!std::isfinite(it.value())) return absl::InvalidArgumentError("operators: non-finite gradient entry");
        rows.push_back(it.row() + which * n);
        cols.push_back(it.col());
        values.push_back(static_cast<float>(it.value()));
      }
    }
  }
  const int64_t count = static_cast<int64_t>(values.size());
  torch::Tensor indices = torch::empty({2, count}, torch::kInt64);
  std::copy(rows.begin(), rows.end(), indices.data_ptr<int64_t>());
  std::copy(cols.begin(), cols.end(), indices.data_ptr<int64_t>() + count);
  torch::Tensor vals = torch::from_blob(values.data(), {count}, torch::kFloat32).clone();
  t.gradients = torch::sparse_coo_tensor(indices, vals, {2 * n, n}).coalesce().to(device);
  return t;
}

}  // namespace meshae::nn
