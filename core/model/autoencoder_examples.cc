#include "core/model/autoencoder_examples.h"

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/data/dataset_ground_truth.h"
#include "core/fmap/axiomatic_matching.h"
#include "core/mesh/normalization.h"
#include "core/model/latent_codec.h"

namespace meshae {
namespace {

absl::StatusOr<PreparedShape> PrepareShapeUnannotated(const Dataset& dataset, int shape, const SavedBasis& basis,
                                                      const BasisBuildOptions& build, OperatorCache& cache,
                                                      const PrepareShapeOptions& options) {
  if (shape < 0 || shape >= static_cast<int>(dataset.shapes.size())) {
    return absl::OutOfRangeError(absl::StrCat("shape index ", shape, " outside the dataset"));
  }
  const DatasetShape& info = dataset.shapes[shape];
  MESHAE_ASSIGN_OR_RETURN(const int t, basis.TemplateIndex(info.category));
  const BasisTemplate& tmpl = basis.templates[t];
  MESHAE_ASSIGN_OR_RETURN(const int template_shape, dataset.ShapeIndex(tmpl.shape_name));

  PreparedShape out;
  MESHAE_ASSIGN_OR_RETURN(out.file_mesh, LoadShapeMesh(dataset, shape, build.mesh_read));
  TriMesh mesh = out.file_mesh;
  MESHAE_ASSIGN_OR_RETURN(out.normalization, NormalizeArea(mesh));
  MESHAE_ASSIGN_OR_RETURN(std::shared_ptr<const MeshOperators> ops,
                          cache.GetOrCompute(mesh, options.operators ? *options.operators
                                                                     : TemplateOperatorOptions(build)));

  const bool ground_truth_maps = build.maps == PointMapSource::kGroundTruth;
  // Without ground truth, the maps come from the matcher the basis was built with (learned or axiomatic).
  const auto match = [&build](const TriMesh& source, const MeshOperators& source_ops, const TriMesh& target,
                              const MeshOperators& target_ops) -> absl::StatusOr<std::vector<int>> {
    if (build.maps == PointMapSource::kLearned && build.matcher != nullptr) {
      LearnedMatchOptions learned = build.learned_match;
      learned.cancel = build.match.cancel;
      learned.raw_map = false;
      MESHAE_ASSIGN_OR_RETURN(LearnedMatch m, build.matcher->Match(source, source_ops, target, target_ops, learned));
      return std::move(m.target_to_source);
    }
    MESHAE_ASSIGN_OR_RETURN(AxiomaticMatch m, MatchAxiomatic(source, source_ops, target, target_ops, build.match));
    return std::move(m.target_to_source);
  };
  std::vector<int> shape_to_template, template_to_shape;
  if (ground_truth_maps) {
    MESHAE_ASSIGN_OR_RETURN(shape_to_template, DenseGroundTruthMap(dataset, shape, template_shape, mesh, tmpl.mesh));
  } else {
    MESHAE_ASSIGN_OR_RETURN(shape_to_template, match(tmpl.mesh, tmpl.operators, mesh, *ops));
  }
  if (ground_truth_maps || options.ground_truth_target) {
    MESHAE_ASSIGN_OR_RETURN(template_to_shape, DenseGroundTruthMap(dataset, template_shape, shape, tmpl.mesh, mesh));
  } else {
    MESHAE_ASSIGN_OR_RETURN(template_to_shape, match(mesh, *ops, tmpl.mesh, tmpl.operators));
  }
  AutoencoderExample& e = out.example;
  e.name = info.name;
  e.category = info.category;
  e.template_index = t;
  MESHAE_ASSIGN_OR_RETURN(e.Ytilde, ShapeLatentBasis(basis, t, *ops, shape_to_template));
  e.ops = std::move(ops);
  e.xyz = mesh.V;
  e.target.resize(static_cast<int64_t>(template_to_shape.size()), 3);
  out.file_target.resize(e.target.rows(), 3);
  for (size_t v = 0; v < template_to_shape.size(); ++v) {
    e.target.row(v) = mesh.V.row(template_to_shape[v]);
    out.file_target.row(v) = out.file_mesh.V.row(template_to_shape[v]);
  }
  return out;
}

}  // namespace

absl::StatusOr<PreparedShape> PrepareShape(const Dataset& dataset, int shape, const SavedBasis& basis,
                                           const BasisBuildOptions& build, OperatorCache& cache,
                                           const PrepareShapeOptions& options) {
  absl::StatusOr<PreparedShape> prepared = PrepareShapeUnannotated(dataset, shape, basis, build, cache, options);
  if (!prepared.ok() && shape >= 0 && shape < static_cast<int>(dataset.shapes.size())) {
    return Annotate(prepared.status(), absl::StrCat("shape ", dataset.shapes[shape].name));
  }
  return prepared;
}

absl::StatusOr<std::vector<AutoencoderExample>> BuildAutoencoderExamples(
    const Dataset& dataset, const std::vector<int>& shapes, const SavedBasis& basis, const BasisBuildOptions& build,
    OperatorCache& cache, const BasisBuildProgressCallback& progress) {
  if (shapes.empty()) return absl::InvalidArgumentError("no shapes to prepare");
  std::vector<AutoencoderExample> examples;
  examples.reserve(shapes.size());
  for (size_t i = 0; i < shapes.size(); ++i) {
    if (progress) {
      BasisBuildProgress p;
      p.stage = "examples";
      p.step = static_cast<int64_t>(i) + 1;
      p.total = static_cast<int64_t>(shapes.size());
      if (shapes[i] >= 0 && shapes[i] < static_cast<int>(dataset.shapes.size())) p.item = dataset.shapes[shapes[i]].name;
      MESHAE_RETURN_IF_ERROR(progress(p));
    }
    MESHAE_ASSIGN_OR_RETURN(PreparedShape prepared, PrepareShape(dataset, shapes[i], basis, build, cache));
    examples.push_back(std::move(prepared.example));
  }
  return examples;
}

}  // namespace meshae
