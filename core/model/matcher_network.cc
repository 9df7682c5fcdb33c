#include "core/model/matcher_network.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/nn/functional_map_layer.h"
#include "core/spectral/descriptors.h"

namespace meshae {

absl::Status CheckMatcherConfig(const MatcherConfig& c) {
  const auto positive = [](int v, const char* name) -> absl::Status {
    if (v < 1) return absl::InvalidArgumentError(absl::StrCat("matcher ", name, " must be >= 1, got ", v));
    return absl::OkStatus();
  };
  MESHAE_RETURN_IF_ERROR(positive(c.k, "k"));
  MESHAE_RETURN_IF_ERROR(positive(c.k_eig, "k_eig"));
  MESHAE_RETURN_IF_ERROR(positive(c.wks_energies, "wks_energies"));
  MESHAE_RETURN_IF_ERROR(positive(c.width, "width"));
  MESHAE_RETURN_IF_ERROR(positive(c.blocks, "blocks"));
  MESHAE_RETURN_IF_ERROR(positive(c.features, "features"));
  if (!(c.dropout_probability >= 0 && c.dropout_probability < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("matcher dropout_probability must be in [0, 1), got ", c.dropout_probability));
  }
  if (!(c.mu >= 0) || !std::isfinite(c.mu)) {
    return absl::InvalidArgumentError(absl::StrCat("matcher mu must be finite and >= 0, got ", c.mu));
  }
  return absl::OkStatus();
}

absl::StatusOr<MatcherShape> PrepareMatcherShape(const MeshOperators& ops, const MatcherConfig& config) {
  MESHAE_RETURN_IF_ERROR(CheckMatcherConfig(config));
  if (ops.k() < std::max(config.k, config.k_eig)) {
    return absl::InvalidArgumentError(absl::StrCat("matcher: the operators have ", ops.k(), " eigenpairs, it needs ",
                                                   std::max(config.k, config.k_eig)));
  }
  MatcherShape shape;
  MESHAE_ASSIGN_OR_RETURN(shape.ops, nn::ToOperatorTensors(ops, config.k_eig));
  WksOptions wks;
  wks.num_energies = config.wks_energies;
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd input, WaveKernelSignature(ops.evals, ops.evecs, ops.mass, wks));
  shape.input = nn::ToTensor(input).to(torch::kFloat32);
  shape.projection = shape.ops.evecs_t_mass.slice(0, 0, config.k);
  shape.evals = shape.ops.evals.slice(0, 0, config.k);
  return shape;
}

MatcherNetworkImpl::MatcherNetworkImpl(const MatcherConfig& config) : config_(config) {
  nn::DiffusionNetOptions o;
  o.in_channels = config.wks_energies;
  o.out_channels = config.features;
  o.width = config.width;
  o.blocks = config.blocks;
  o.dropout = config.dropout;
  o.dropout_probability = config.dropout_probability;
  torch::manual_seed(config.seed);
  network = register_module("network", nn::DiffusionNet(o));
}

torch::Tensor MatcherNetworkImpl::forward(const MatcherShape& shape) { return network->forward(shape.input, shape.ops); }

torch::Tensor MatcherNetworkImpl::SpectralCoefficients(const MatcherShape& shape) {
  return torch::matmul(shape.projection, forward(shape));
}

torch::Tensor MatcherLoss(MatcherNetwork& network, const std::vector<const MatcherShape*>& shapes) {
  TORCH_CHECK(shapes.size() >= 2, "the matcher loss needs at least two shapes");
  std::vector<torch::Tensor> coefficients;
  coefficients.reserve(shapes.size());
  for (const MatcherShape* s : shapes) coefficients.push_back(network->SpectralCoefficients(*s));
  const nn::FunctionalMapLayerOptions layer{network->config().mu};
  torch::Tensor total = torch::zeros({}, coefficients.front().options());
  int64_t pairs = 0;
  for (size_t i = 0; i < shapes.size(); ++i) {
    for (size_t j = i + 1; j < shapes.size(); ++j) {
      const torch::Tensor cij = nn::SolveFunctionalMapLayer(coefficients[i], coefficients[j],
                                                            nn::ResolventMask(shapes[i]->evals, shapes[j]->evals), layer);
      const torch::Tensor cji = nn::SolveFunctionalMapLayer(coefficients[j], coefficients[i],
                                                            nn::ResolventMask(shapes[j]->evals, shapes[i]->evals), layer);
      total = total + nn::FunctionalMapPairLoss(cij, cji);
      ++pairs;
    }
  }
  return total / static_cast<double>(pairs);
}

}  // namespace meshae
