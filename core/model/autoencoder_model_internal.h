// The LibTorch side of AutoencoderModel, for the training loop and tests (core/model/autoencoder_training.cc).
// Includes <torch/torch.h>: include it only where the network itself is needed.
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include <torch/torch.h>

#include "absl/status/statusor.h"
#include "core/model/autoencoder_model.h"
#include "core/nn/mesh_autoencoder.h"
#include "core/nn/operator_tensors.h"

namespace meshae {

struct AutoencoderModel::Impl {
  std::shared_ptr<const SavedBasis> basis;
  AutoencoderConfig config;
  nn::MeshAutoencoder network{nullptr};
  std::vector<nn::TemplateTensors> templates;  // one per basis template
  std::optional<nn::MatmulPrecision> inference_precision;  // SetInferencePrecision

  // The pooling matrix of a shape (k2 by #V spectral, 1 by #V global) as a float tensor.
  absl::StatusOr<torch::Tensor> PoolingMatrix(const MeshOperators& shape_ops, const Eigen::MatrixXd& Ytilde_s) const;
};

}  // namespace meshae
