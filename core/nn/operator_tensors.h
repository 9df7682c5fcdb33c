// A mesh's DiffusionNet operators as LibTorch tensors (DESIGN.md section 6). core/spectral computes them in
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
  // gradX stacked over gradY: one sparse (2 #V) by #V matrix, so that both gradient components come from one
  // sparse product (measured: one stacked COO product is faster than two, and COO beats CSR here).
  torch::Tensor gradients;
  int64_t num_vertices() const { return mass.size(0); }
  int64_t k() const { return evals.size(0); }
  size_t ApproximateBytes() const;
};

// `k_eig` leading eigenpairs of `ops` (ops.k() >= k_eig; InvalidArgument otherwise or when the gradients are
// missing or anything is non-finite). `device`: where the tensors live (CPU unless a CUDA build is available).
absl::StatusOr<OperatorTensors> ToOperatorTensors(const MeshOperators& ops, int k_eig,
                                                  torch::Device device = torch::kCPU);

// Row-major #V by cols double matrix -> float tensor on `device`.
torch::Tensor ToTensor(const Eigen::MatrixXd& m, torch::Device device = torch::kCPU);
Eigen::MatrixXd ToEigen(const torch::Tensor& t);  // any 2-D (or 1-D: one column) float/double tensor

}  // namespace meshae::nn
