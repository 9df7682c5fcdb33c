// Dataset shapes prepared for the autoencoder (training and evaluation): read, area-normalise, operators with
// DiffusionNet's eigenpairs and gradients (through an OperatorCache, so with a disk tier each training mesh is
// eigensolved once, ever), the point map to the category's template (ground truth or axiomatic), the shape's latent
// basis Ytilde_s = C_ts Ytilde_t, and the target X_s[T_ts] on the template's vertices.
//
// Training shapes get Ytilde_s from their map to the template like any other shape, not the CCLB's own Y_i: the
// encoder then sees at training exactly what it sees at serve time.
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/model/autoencoder_training.h"
#include "core/model/basis_builder.h"
#include "core/model/saved_basis.h"
#include "core/spectral/operator_cache.h"

namespace meshae {

// What an example also keeps for evaluation in the dataset file's frame.
struct PreparedShape {
  AutoencoderExample example;
  SimilarityTransform normalization;  // removed from the file: example.xyz = normalization.Apply(file V)
  VertexMatrix file_target;           // the target in file coordinates (the metric's frame)
  TriMesh file_mesh;                  // as read
};

// `build` supplies the map source, matching options and mesh reading; operators use
// TemplateOperatorOptions(build) (k_eig, gradients). Errors name the shape. Progress stage "examples".
absl::StatusOr<PreparedShape> PrepareShape(const Dataset& dataset, int shape, const SavedBasis& basis,
                                           const BasisBuildOptions& build, OperatorCache& cache);

absl::StatusOr<std::vector<AutoencoderExample>> BuildAutoencoderExamples(
    const Dataset& dataset, const std::vector<int>& shapes, const SavedBasis& basis, const BasisBuildOptions& build,
    OperatorCache& cache, const BasisBuildProgressCallback& progress = nullptr);

}  // namespace meshae
