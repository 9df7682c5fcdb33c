// The learned matcher's network and its unsupervised loss (docs/design.md section 8, the paper's stage 1): a
// DiffusionNet turns an intrinsic per-vertex input (WKS, so inputs need no common orientation) into features F_i;
// their coefficients in the first k eigenfunctions, A_i = Phi_i^T M_i F_i, give the functional maps of every
// ordered pair of a set of shapes through the differentiable layer (core/nn/functional_map_layer.h), and the loss
// asks those maps to be bijective and orthogonal. One forward pass per shape serves all of its pairs.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include <torch/torch.h>

#include "absl/status/statusor.h"
#include "core/model/matcher_config.h"
#include "core/mesh/tri_mesh.h"
#include "core/nn/diffusion_net.h"
#include "core/nn/operator_tensors.h"
#include "core/spectral/mesh_operators.h"

namespace meshae {

// What the network needs of one shape, computed once (its operators' tensors, its WKS, the projection onto the
// first k eigenfunctions and their eigenvalues).
struct MatcherShape {
  nn::OperatorTensors ops;
  torch::Tensor input;       // #V by wks_energies (WKS) or 3 (xyz), float
  torch::Tensor projection;  // k by #V: Phi_k^T M
  torch::Tensor evals;       // k, float
};

// InvalidArgument when the operators have fewer than max(k, k_eig) eigenpairs or no gradients.
// `mesh`: the area-normalised mesh the operators belong to (its xyz is the xyz input).
absl::StatusOr<MatcherShape> PrepareMatcherShape(const TriMesh& mesh, const MeshOperators& ops,
                                                 const MatcherConfig& config);

class MatcherNetworkImpl : public torch::nn::Module {
 public:
  explicit MatcherNetworkImpl(const MatcherConfig& config);
  // #V by features.
  torch::Tensor forward(const MatcherShape& shape);
  // A = Phi_k^T M F: k by features.
  torch::Tensor SpectralCoefficients(const MatcherShape& shape);
  const MatcherConfig& config() const { return config_; }

  nn::DiffusionNet network{nullptr};

 private:
  MatcherConfig config_;
};
TORCH_MODULE(MatcherNetwork);

// The stage-1 loss over every ordered pair of `shapes` (at least 2): for each unordered pair, C_ij and C_ji from
// the layer and FunctionalMapPairLoss of the two (plus the coupling term of both when its weight is > 0), averaged
// over the pairs. One forward pass per shape. `generator` draws the coupling samples (needed when it is on).
torch::Tensor MatcherLoss(MatcherNetwork& network, const std::vector<const MatcherShape*>& shapes,
                          const MatcherLossOptions& options = {}, std::mt19937_64* generator = nullptr);

}  // namespace meshae
