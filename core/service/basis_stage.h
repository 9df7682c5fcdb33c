// The stage every kind built on a latent basis starts with (linear, autoencoder, global pooling): the map network
// and CLB/CCLB of the split's train shapes (BuildLatentBasis), and the manifest sections it contributes.
// Internal to the kinds' trainers (core/service/*_kind.cc).
#pragma once

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/model/basis_builder.h"
#include "core/service/model_trainer.h"

namespace meshae {

struct BasisStage {
  BasisBuildOptions build;  // the spec's, with the shared cache and the template eigenpairs the kind needs
  BuiltBasis built;         // its config carries the dataset label and split
  nlohmann::json config;    // k1, k2, maps, category_aligned
  nlohmann::json training;  // dataset, split, shapes, edges, basis_seconds, categories
  nlohmann::json metrics;   // consistency_error, clb_constraint_error
};

// `template_k_eig`: eigenpairs the templates' operators need beyond the build's own (a DiffusionNet's k_eig; 0
// for none).
absl::StatusOr<BasisStage> RunBasisStage(const KindTrainingInput& input, int template_k_eig = 0);

// The pipeline's callback as the basis builder's (stages "operators", "maps", "basis", "examples").
BasisBuildProgressCallback BasisProgress(const ModelTrainingCallback& progress);

}  // namespace meshae
