// Dataset shapes prepared for the autoencoder (training and evaluation): read, area-normalise, operators with
// DiffusionNet's eigenpairs and gradients (through an OperatorCache, so with a disk tier each training mesh is
// eigensolved once, ever), the point map to the category's template (ground truth or axiomatic), the shape's latent
// basis Ytilde_s = C_ts Ytilde_t, and the target X_s[T_ts] on the template's vertices.
//
// Training shapes get Ytilde_s from their map to the template like any other shape, not the CCLB's own Y_i: the
// encoder then sees at training exactly what it sees at serve time.
#pragma once

#include <optional>
#include <vector>

#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/model/autoencoder_training.h"
#include "core/model/basis_builder.h"
#include "core/model/saved_basis.h"
#include "core/spectral/operator_cache.h"

namespace meshae {

// A shape's point maps to and from its category's template: the expensive part of an example whose maps are
// estimated (learned or axiomatic), and all a data-parallel build sends between ranks to share one.
struct ShapeTemplateMaps {
  std::vector<int> shape_to_template;  // the template vertex of every shape vertex (for Ytilde_s)
  std::vector<int> template_to_shape;  // the shape vertex of every template vertex (for the target X_s[T_ts])
};

// What an example also keeps for evaluation in the dataset file's frame.
struct PreparedShape {
  AutoencoderExample example;
  SimilarityTransform normalization;  // removed from the file: example.xyz = normalization.Apply(file V)
  VertexMatrix file_target;           // the target in file coordinates (the metric's frame)
  TriMesh file_mesh;                  // as read
  ShapeTemplateMaps maps;             // the maps the example was made from
};

struct PrepareShapeOptions {
  // Evaluation sets this: the target (example.target and file_target) then comes from the dataset's ground-truth
  // correspondence whatever build.maps says, so a metric never scores against an estimated map. Training leaves
  // it false: its target follows the maps it learns from (and a collection without ground truth can train).
  bool ground_truth_target = false;
  // The shape's operators; unset: TemplateOperatorOptions(build) (DiffusionNet's k_eig and gradients). The linear
  // codec's evaluation asks for NetworkShapeOperatorOptions(build), which is all its encoder needs.
  std::optional<MeshOperatorOptions> operators;
  // Set: these maps, not new ones (a data-parallel build computes each shape's on one rank). Their lengths are
  // checked against the meshes.
  const ShapeTemplateMaps* maps = nullptr;
};

// `build` supplies the map source, matching options and mesh reading. Errors name the shape.
absl::StatusOr<PreparedShape> PrepareShape(const Dataset& dataset, int shape, const SavedBasis& basis,
                                           const BasisBuildOptions& build, OperatorCache& cache,
                                           const PrepareShapeOptions& options = {});

// The examples of `shapes`, progress stage "examples". With build.parallel, each shape's operators and maps are
// computed by one rank (the operators into the shared cache directory, the maps sent through the rendezvous
// store) and every rank then assembles every example.
absl::StatusOr<std::vector<AutoencoderExample>> BuildAutoencoderExamples(
    const Dataset& dataset, const std::vector<int>& shapes, const SavedBasis& basis, const BasisBuildOptions& build,
    OperatorCache& cache, const BasisBuildProgressCallback& progress = nullptr);

}  // namespace meshae
