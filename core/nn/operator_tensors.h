// A mesh's DiffusionNet operators as LibTorch tensors (docs/design.md section 6). core/spectral computes them in
// double once per mesh (and caches them); this converts them once to float32 tensors in the layouts the network's
// hot loops want, so a training loop that visits a mesh every epoch never converts again.
#pragma once

#include <cstdint>

#include <torch/torch.h>

#include "absl/status/statusor.h"
#include "core/spectral/mesh_operators.h"

namespace meshae::nn {

struct OperatorTensors {
  torch::Tensor mass;            // #V, float
  torch::Tensor evals;           // k_eig
  torch::Tensor evecs;           // #V by k_eig
  torch::Tensor evecs_t_mass;    // k_eig by #V: Phi^T M, the projection onto the basis (precomputed once)
  // bfloat16 copies of evecs and evecs_t_mass, made only when the conversion ran under bfloat16 matmul precision
  // (core/nn/matmul_precision.h); otherwise undefined and the network casts per product.
  torch::Tensor evecs_bf16, evecs_t_mass_bf16;
  // gradX stacked over gradY: one sparse (2 #V) by #V matrix, so that both gradient components come from one
  // sparse product (measured: one stacked COO product is faster than two, and COO beats CSR here;
  // docs/benchmarks.md, "DiffusionNet (LibTorch)").
  torch::Tensor gradients;
  // The same two operators for the CPU kernel the network uses (GradientProduct below), over the union of their
  // sparsity patterns (both are the 1-ring of L): CSR rows of [gradX | gradY] with the two values of an entry side
  // by side, and the same for the transpose (the backward product). Measured on a 5k-vertex mesh, C = 128: the
  // stacked COO torch::mm is slower forward and its backward transposes and re-coalesces the matrix every step;
  // this kernel reads each neighbour row once for both components (docs/benchmarks.md, "DiffusionNet
  // (LibTorch)").
  torch::Tensor gradient_row_offsets;    // #V + 1, int64
  torch::Tensor gradient_columns;        // nnz, int64
  torch::Tensor gradient_values;         // nnz by 2 (x, y), float
  torch::Tensor gradient_t_row_offsets;  // transpose: #V + 1
  torch::Tensor gradient_t_columns;      // nnz
  torch::Tensor gradient_t_values;       // nnz by 2
  int64_t num_vertices() const { return mass.size(0); }
  int64_t k() const { return evals.size(0); }
  size_t ApproximateBytes() const;
};

// `k_eig` leading eigenpairs of `ops` (ops.k() >= k_eig; InvalidArgument otherwise or when the gradients are
// missing or anything is non-finite). `device`: where the tensors live (CPU unless a CUDA build is available).
absl::StatusOr<OperatorTensors> ToOperatorTensors(const MeshOperators& ops, int k_eig,
                                                  torch::Device device = torch::kCPU);

// Fills evecs_bf16 and evecs_t_mass_bf16 if they are missing (ToOperatorTensors does when it runs under bfloat16
// matmul precision; a training run in bfloat16 calls this for operators converted before it started).
void AddBFloat16Copies(OperatorTensors& tensors);

// [gradX x | gradY x] (#V by 2C: the two gradient components of a channel side by side in a row, the layout that
// lets the complex-linear map be one 2C x 2C product) with autograd. CPU float inputs use the CSR kernel (x's
// backward through the transpose); otherwise (another device) the stacked COO product torch::mm(ops.gradients, x).
torch::Tensor GradientProduct(const OperatorTensors& ops, const torch::Tensor& x);

// Row-major #V by cols double matrix -> float tensor on `device`.
torch::Tensor ToTensor(const Eigen::MatrixXd& m, torch::Device device = torch::kCPU);
Eigen::MatrixXd ToEigen(const torch::Tensor& t);  // any 2-D (or 1-D: one column) float/double tensor

}  // namespace meshae::nn
