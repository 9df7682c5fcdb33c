#include "core/nn/operator_tensors.h"

#include <algorithm>
#include <cmath>
#include <tuple>
#include <utility>
#include <vector>

#include <ATen/Parallel.h>

#include "absl/strings/str_cat.h"
#include "core/nn/matmul_precision.h"

namespace meshae::nn {

size_t OperatorTensors::ApproximateBytes() const {
  size_t bytes = 0;
  for (const torch::Tensor* t : {&mass, &evals, &evecs, &evecs_t_mass, &evecs_bf16, &evecs_t_mass_bf16}) {
    if (t->defined()) bytes += t->numel() * t->element_size();
  }
  if (gradients.defined()) bytes += gradients._nnz() * (2 * sizeof(int64_t) + sizeof(float));
  for (const torch::Tensor* t : {&gradient_row_offsets, &gradient_columns, &gradient_values, &gradient_t_row_offsets,
                                 &gradient_t_columns, &gradient_t_values}) {
    if (t->defined()) bytes += t->numel() * t->element_size();
  }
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

namespace {

// out[i] = [sum_k wx_k x[columns[k]] | sum_k wy_k x[columns[k]]] for the CSR rows i (out is n by 2C).
// Cloned for AVX-512 / AVX2 (the project builds for baseline x86-64): the inner loop over channels vectorises.
__attribute__((target_clones("avx512f", "avx2", "default")))
void PairedSpmmRows(int64_t begin, int64_t end, int64_t n, int64_t channels, const int64_t* offsets,
                    const int64_t* columns, const float* values, const float* x, float* out) {
  for (int64_t i = begin; i < end; ++i) {
    float* ox = out + i * 2 * channels;
    float* oy = ox + channels;
    std::fill(ox, ox + 2 * channels, 0.0f);
    for (int64_t k = offsets[i]; k < offsets[i + 1]; ++k) {
      const float wx = values[2 * k], wy = values[2 * k + 1];
      const float* xr = x + columns[k] * channels;
      for (int64_t c = 0; c < channels; ++c) {
        ox[c] += wx * xr[c];
        oy[c] += wy * xr[c];
      }
    }
  }
}

// dx[j] = sum_k (wx * dgx[i_k] + wy * dgy[i_k]) over the transpose's CSR rows j (grad is n by 2C: [dgx | dgy]).
__attribute__((target_clones("avx512f", "avx2", "default")))
void PairedSpmmTransposeRows(int64_t begin, int64_t end, int64_t n, int64_t channels, const int64_t* offsets,
                             const int64_t* columns, const float* values, const float* grad, float* out) {
  for (int64_t j = begin; j < end; ++j) {
    float* o = out + j * channels;
    std::fill(o, o + channels, 0.0f);
    for (int64_t k = offsets[j]; k < offsets[j + 1]; ++k) {
      const float wx = values[2 * k], wy = values[2 * k + 1];
      const float* gx = grad + columns[k] * 2 * channels;
      const float* gy = gx + channels;
      for (int64_t c = 0; c < channels; ++c) o[c] += wx * gx[c] + wy * gy[c];
    }
  }
}

torch::Tensor PairedSpmm(const torch::Tensor& offsets, const torch::Tensor& columns, const torch::Tensor& values,
                         const torch::Tensor& x_in) {
  const torch::Tensor x = x_in.contiguous();
  const int64_t n = offsets.size(0) - 1, channels = x.size(1);
  torch::Tensor out = torch::empty({n, 2 * channels}, x.options());
  const int64_t* o = offsets.data_ptr<int64_t>();
  const int64_t* c = columns.data_ptr<int64_t>();
  const float* v = values.data_ptr<float>();
  const float* xp = x.data_ptr<float>();
  float* op = out.data_ptr<float>();
  at::parallel_for(0, n, 256, [&](int64_t b, int64_t e) { PairedSpmmRows(b, e, n, channels, o, c, v, xp, op); });
  return out;
}

torch::Tensor PairedSpmmTranspose(const torch::Tensor& offsets, const torch::Tensor& columns,
                                  const torch::Tensor& values, const torch::Tensor& grad_in) {
  const torch::Tensor grad = grad_in.contiguous();
  const int64_t n = offsets.size(0) - 1, channels = grad.size(1) / 2;
  torch::Tensor out = torch::empty({n, channels}, grad.options());
  const int64_t* o = offsets.data_ptr<int64_t>();
  const int64_t* c = columns.data_ptr<int64_t>();
  const float* v = values.data_ptr<float>();
  const float* gp = grad.data_ptr<float>();
  float* op = out.data_ptr<float>();
  at::parallel_for(0, n, 256,
                   [&](int64_t b, int64_t e) { PairedSpmmTransposeRows(b, e, n, channels, o, c, v, gp, op); });
  return out;
}

class GradientProductFunction : public torch::autograd::Function<GradientProductFunction> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                               const OperatorTensors* ops) {
    ctx->saved_data["offsets"] = ops->gradient_t_row_offsets;
    ctx->saved_data["columns"] = ops->gradient_t_columns;
    ctx->saved_data["values"] = ops->gradient_t_values;
    return PairedSpmm(ops->gradient_row_offsets, ops->gradient_columns, ops->gradient_values, x);
  }
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad_outputs) {
    const torch::Tensor dx = PairedSpmmTranspose(ctx->saved_data["offsets"].toTensor(),
                                                 ctx->saved_data["columns"].toTensor(),
                                                 ctx->saved_data["values"].toTensor(), grad_outputs[0]);
    return {dx, torch::Tensor()};
  }
};

// CSR (offsets, columns, values as pairs) of the entries (row, col, wx, wy), sorted by row then column.
struct PairedEntry {
  int64_t row, col;
  float wx, wy;
};

void ToPairedCsr(std::vector<PairedEntry> entries, int64_t n, torch::Tensor& offsets, torch::Tensor& columns,
                 torch::Tensor& values) {
  std::sort(entries.begin(), entries.end(),
            [](const PairedEntry& a, const PairedEntry& b) { return std::tie(a.row, a.col) < std::tie(b.row, b.col); });
  // Merge duplicates (an entry of gradX and the same entry of gradY arrive separately).
  std::vector<PairedEntry> merged;
  merged.reserve(entries.size());
  for (const PairedEntry& e : entries) {
    if (!merged.empty() && merged.back().row == e.row && merged.back().col == e.col) {
      merged.back().wx += e.wx;
      merged.back().wy += e.wy;
    } else {
      merged.push_back(e);
    }
  }
  const int64_t nnz = static_cast<int64_t>(merged.size());
  offsets = torch::zeros({n + 1}, torch::kInt64);
  columns = torch::empty({nnz}, torch::kInt64);
  values = torch::empty({nnz, 2}, torch::kFloat32);
  int64_t* o = offsets.data_ptr<int64_t>();
  int64_t* c = columns.data_ptr<int64_t>();
  float* v = values.data_ptr<float>();
  for (int64_t k = 0; k < nnz; ++k) {
    ++o[merged[k].row + 1];
    c[k] = merged[k].col;
    v[2 * k] = merged[k].wx;
    v[2 * k + 1] = merged[k].wy;
  }
  for (int64_t i = 0; i < n; ++i) o[i + 1] += o[i];
}

}  // namespace

torch::Tensor GradientProduct(const OperatorTensors& ops, const torch::Tensor& x) {
  if (x.is_cpu() && x.scalar_type() == torch::kFloat32 && x.dim() == 2 && ops.gradient_row_offsets.defined() &&
      ops.gradient_row_offsets.is_cpu()) {
    return GradientProductFunction::apply(x, &ops);
  }
  const int64_t n = x.size(0);
  const torch::Tensor stacked = torch::mm(ops.gradients, x);  // [gradX x; gradY x]
  return torch::cat({stacked.narrow(0, 0, n), stacked.narrow(0, n, n)}, 1);
}

void AddBFloat16Copies(OperatorTensors& tensors) {
  if (!tensors.evecs_bf16.defined()) tensors.evecs_bf16 = tensors.evecs.to(torch::kBFloat16);
  if (!tensors.evecs_t_mass_bf16.defined()) tensors.evecs_t_mass_bf16 = tensors.evecs_t_mass.to(torch::kBFloat16);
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
  if (CurrentMatmulPrecision() == MatmulPrecision::kBFloat16) AddBFloat16Copies(t);

  // Stack gradX over gradY as COO (row, col, value).
  const int64_t nnz = ops.grad_x.nonZeros() + ops.grad_y.nonZeros();
  std::vector<int64_t> rows, cols;
  std::vector<float> values;
  std::vector<PairedEntry> paired, paired_t;
  paired.reserve(nnz);
  paired_t.reserve(nnz);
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
        const float w = static_cast<float>(it.value());
        paired.push_back({it.row(), it.col(), which == 0 ? w : 0.0f, which == 1 ? w : 0.0f});
        paired_t.push_back({it.col(), it.row(), which == 0 ? w : 0.0f, which == 1 ? w : 0.0f});
      }
    }
  }
  const int64_t count = static_cast<int64_t>(values.size());
  torch::Tensor indices = torch::empty({2, count}, torch::kInt64);
  std::copy(rows.begin(), rows.end(), indices.data_ptr<int64_t>());
  std::copy(cols.begin(), cols.end(), indices.data_ptr<int64_t>() + count);
  torch::Tensor vals = torch::from_blob(values.data(), {count}, torch::kFloat32).clone();
  t.gradients = torch::sparse_coo_tensor(indices, vals, {2 * n, n}).coalesce().to(device);
  ToPairedCsr(std::move(paired), n, t.gradient_row_offsets, t.gradient_columns, t.gradient_values);
  ToPairedCsr(std::move(paired_t), n, t.gradient_t_row_offsets, t.gradient_t_columns, t.gradient_t_values);
  for (torch::Tensor* p : {&t.gradient_row_offsets, &t.gradient_columns, &t.gradient_values, &t.gradient_t_row_offsets,
                           &t.gradient_t_columns, &t.gradient_t_values}) {
    *p = p->to(device);
  }
  return t;
}

}  // namespace meshae::nn
