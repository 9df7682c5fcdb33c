#include "core/model/matcher_network.h"

#include <algorithm>
#include <cmath>
#include <numeric>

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
  // Bounds a request cannot pass (the networks and eigensolves they imply would not fit a machine).
  const auto at_most = [](int v, int limit, const char* name) -> absl::Status {
    if (v > limit) return absl::InvalidArgumentError(absl::StrCat("matcher ", name, " must be <= ", limit, ", got ", v));
    return absl::OkStatus();
  };
  MESHAE_RETURN_IF_ERROR(at_most(c.k_eig, 1024, "k_eig"));
  MESHAE_RETURN_IF_ERROR(at_most(c.k, c.k_eig, "k (at most k_eig)"));
  MESHAE_RETURN_IF_ERROR(at_most(c.wks_energies, 4096, "wks_energies"));
  MESHAE_RETURN_IF_ERROR(at_most(c.width, 4096, "width"));
  MESHAE_RETURN_IF_ERROR(at_most(c.blocks, 64, "blocks"));
  MESHAE_RETURN_IF_ERROR(at_most(c.features, 4096, "features"));
  if (!(c.dropout_probability >= 0 && c.dropout_probability < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("matcher dropout_probability must be in [0, 1), got ", c.dropout_probability));
  }
  if (!(c.mu >= 0) || !std::isfinite(c.mu)) {
    return absl::InvalidArgumentError(absl::StrCat("matcher mu must be finite and >= 0, got ", c.mu));
  }
  return absl::OkStatus();
}

const char* MatcherInputName(MatcherInput input) { return input == MatcherInput::kXyz ? "xyz" : "wks"; }

absl::StatusOr<MatcherShape> PrepareMatcherShape(const TriMesh& mesh, const MeshOperators& ops,
                                                 const MatcherConfig& config) {
  MESHAE_RETURN_IF_ERROR(CheckMatcherConfig(config));
  if (ops.k() < std::max(config.k, config.k_eig)) {
    return absl::InvalidArgumentError(absl::StrCat("matcher: the operators have ", ops.k(), " eigenpairs, it needs ",
                                                   std::max(config.k, config.k_eig)));
  }
  MatcherShape shape;
  MESHAE_ASSIGN_OR_RETURN(shape.ops, nn::ToOperatorTensors(ops, config.k_eig));
  if (mesh.num_vertices() != ops.num_vertices()) {
    return absl::InvalidArgumentError(absl::StrCat("matcher: the mesh has ", mesh.num_vertices(),
                                                   " vertices, its operators ", ops.num_vertices()));
  }
  if (config.input == MatcherInput::kXyz) {
    shape.input = nn::ToTensor(Eigen::MatrixXd(mesh.V)).to(torch::kFloat32);
    shape.projection = shape.ops.evecs_t_mass.slice(0, 0, config.k);
    shape.evals = shape.ops.evals.slice(0, 0, config.k);
    return shape;
  }
  WksOptions wks;
  wks.num_energies = config.wks_energies;
  // From the first k_eig eigenpairs only: operators computed with more (a larger basis, a longer ZoomOut) must give
  // the input the network was trained on.
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd input,
                          WaveKernelSignature(ops.evals.head(config.k_eig), ops.evecs.leftCols(config.k_eig),
                                              ops.mass, wks));
  shape.input = nn::ToTensor(input).to(torch::kFloat32);
  shape.projection = shape.ops.evecs_t_mass.slice(0, 0, config.k);
  shape.evals = shape.ops.evals.slice(0, 0, config.k);
  return shape;
}

MatcherNetworkImpl::MatcherNetworkImpl(const MatcherConfig& config) : config_(config) {
  nn::DiffusionNetOptions o;
  o.in_channels = config.input == MatcherInput::kXyz ? 3 : config.wks_energies;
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

absl::Status CheckMatcherLossOptions(const MatcherLossOptions& o) {
  if (!(o.coupling_weight >= 0) || !std::isfinite(o.coupling_weight)) {
    return absl::InvalidArgumentError(absl::StrCat("coupling_weight must be finite and >= 0, got ", o.coupling_weight));
  }
  if (o.coupling_vertices < 2) {
    return absl::InvalidArgumentError(absl::StrCat("coupling_vertices must be >= 2, got ", o.coupling_vertices));
  }
  if (!(o.coupling_temperature > 0) || !std::isfinite(o.coupling_temperature)) {
    return absl::InvalidArgumentError(
        absl::StrCat("coupling_temperature must be finite and > 0, got ", o.coupling_temperature));
  }
  return absl::OkStatus();
}

namespace {

// m (or all, if fewer) distinct random vertex indices of a shape with `n` vertices.
torch::Tensor SampleVertices(int64_t n, int m, std::mt19937_64& generator) {
  std::vector<int64_t> all(n);
  std::iota(all.begin(), all.end(), 0);
  const int64_t count = std::min<int64_t>(n, m);
  for (int64_t i = 0; i < count; ++i) {
    std::uniform_int_distribution<int64_t> pick(i, n - 1);
    std::swap(all[i], all[pick(generator)]);
  }
  all.resize(count);
  return torch::tensor(all, torch::kInt64);
}

// ||C_ij - Phi_j^+ Pi_ji Phi_i||^2 on vertex samples (MatcherLossOptions).
torch::Tensor CouplingTerm(const torch::Tensor& c_ij, const torch::Tensor& features_i, const torch::Tensor& features_j,
                           const MatcherShape& i, const MatcherShape& j, const MatcherLossOptions& options,
                           std::mt19937_64& generator) {
  const int k = static_cast<int>(c_ij.size(0));
  const torch::Tensor si = SampleVertices(i.ops.num_vertices(), options.coupling_vertices, generator);
  const torch::Tensor sj = SampleVertices(j.ops.num_vertices(), options.coupling_vertices, generator);
  const torch::Tensor fi = torch::nn::functional::normalize(features_i.index_select(0, si),
                                                            torch::nn::functional::NormalizeFuncOptions().dim(1));
  const torch::Tensor fj = torch::nn::functional::normalize(features_j.index_select(0, sj),
                                                            torch::nn::functional::NormalizeFuncOptions().dim(1));
  const torch::Tensor soft_map = torch::softmax(torch::matmul(fj, fi.t()) / options.coupling_temperature, 1);
  const double scale = static_cast<double>(j.ops.num_vertices()) / static_cast<double>(sj.size(0));
  const torch::Tensor projection_j = j.projection.index_select(1, sj) * scale;       // k by m
  const torch::Tensor basis_i = i.ops.evecs.index_select(0, si).slice(1, 0, k);      // m by k
  const torch::Tensor induced = torch::matmul(projection_j, torch::matmul(soft_map, basis_i));
  return (c_ij - induced).pow(2).sum();
}

}  // namespace

torch::Tensor MatcherLoss(MatcherNetwork& network, const std::vector<const MatcherShape*>& shapes,
                          const MatcherLossOptions& options, std::mt19937_64* generator) {
  TORCH_CHECK(shapes.size() >= 2, "the matcher loss needs at least two shapes");
  const bool coupling = options.coupling_weight > 0;
  TORCH_CHECK(!coupling || generator != nullptr, "the coupling term needs a generator");
  std::vector<torch::Tensor> features, coefficients;
  features.reserve(shapes.size());
  coefficients.reserve(shapes.size());
  for (const MatcherShape* s : shapes) {
    features.push_back(network->forward(*s));
    coefficients.push_back(torch::matmul(s->projection, features.back()));
  }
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
      if (coupling) {
        total = total + options.coupling_weight *
                            (CouplingTerm(cij, features[i], features[j], *shapes[i], *shapes[j], options, *generator) +
                             CouplingTerm(cji, features[j], features[i], *shapes[j], *shapes[i], options, *generator));
      }
      ++pairs;
    }
  }
  return total / static_cast<double>(pairs);
}

}  // namespace meshae
