#include "core/model/autoencoder_examples.h"

#include <optional>
#include <string_view>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/data/dataset_ground_truth.h"
#include "core/distributed/sharded_work.h"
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
  std::vector<int>& shape_to_template = out.maps.shape_to_template;
  std::vector<int>& template_to_shape = out.maps.template_to_shape;
  if (options.maps != nullptr) {
    if (options.maps->shape_to_template.size() != static_cast<size_t>(mesh.V.rows()) ||
        options.maps->template_to_shape.size() != static_cast<size_t>(tmpl.mesh.V.rows())) {
      return absl::InvalidArgumentError(absl::StrCat(
          "given maps of ", options.maps->shape_to_template.size(), " and ", options.maps->template_to_shape.size(),
          " vertices for a shape of ", mesh.V.rows(), " and a template of ", tmpl.mesh.V.rows()));
    }
    for (int v : options.maps->template_to_shape) {
      if (v < 0 || v >= mesh.V.rows()) return absl::InvalidArgumentError("a given template map leaves the shape");
    }
    out.maps = *options.maps;  // shape_to_template is checked by ShapeLatentBasis
  } else {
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
  distributed::DataParallelGroup* group = build.parallel.get();
  const auto report = [&](int64_t step, int64_t total, size_t i) -> absl::Status {
    if (!progress) return absl::OkStatus();
    BasisBuildProgress p;
    p.stage = "examples";
    p.step = step;
    p.total = total;
    if (shapes[i] >= 0 && shapes[i] < static_cast<int>(dataset.shapes.size())) p.item = dataset.shapes[shapes[i]].name;
    return progress(p);
  };
  // Data-parallel: each shape's operators (into the shared disk tier) and maps on one rank; the maps travel, and
  // the rank keeps the examples it prepared.
  std::vector<std::optional<AutoencoderExample>> own(shapes.size());
  std::vector<ShapeTemplateMaps> shared_maps;
  if (group != nullptr) {
    int64_t step = 0;
    const int64_t mine = distributed::ItemsOfThisRank(group, static_cast<int64_t>(shapes.size()));
    MESHAE_ASSIGN_OR_RETURN(
        const std::vector<std::string> packed,
        distributed::ComputeItemsAcrossRanks(
            group, static_cast<int64_t>(shapes.size()),
            [&](int64_t i) -> absl::StatusOr<std::string> {
              MESHAE_RETURN_IF_ERROR(report(++step, mine, i));
              MESHAE_ASSIGN_OR_RETURN(PreparedShape prepared, PrepareShape(dataset, shapes[i], basis, build, cache));
              own[i] = std::move(prepared.example);
              return distributed::PackIndices(
                  {std::move(prepared.maps.shape_to_template), std::move(prepared.maps.template_to_shape)});
            },
            "the training examples' maps"));
    shared_maps.resize(packed.size());
    for (size_t i = 0; i < packed.size(); ++i) {
      if (own[i]) continue;
      MESHAE_ASSIGN_OR_RETURN(std::vector<std::vector<int>> maps, distributed::UnpackIndices(packed[i], 2));
      shared_maps[i].shape_to_template = std::move(maps[0]);
      shared_maps[i].template_to_shape = std::move(maps[1]);
    }
  }
  const int64_t misses_before = cache.stats().misses;
  std::vector<AutoencoderExample> examples;
  examples.reserve(shapes.size());
  const absl::Status assembled = [&]() -> absl::Status {
    for (size_t i = 0; i < shapes.size(); ++i) {
      if (own[i]) {
        examples.push_back(*std::move(own[i]));
        continue;
      }
      if (group == nullptr) MESHAE_RETURN_IF_ERROR(report(static_cast<int64_t>(i) + 1, shapes.size(), i));
      PrepareShapeOptions options;
      if (group != nullptr) options.maps = &shared_maps[i];
      MESHAE_ASSIGN_OR_RETURN(PreparedShape prepared, PrepareShape(dataset, shapes[i], basis, build, cache, options));
      examples.push_back(std::move(prepared.example));
    }
    return absl::OkStatus();
  }();
  // Every rank's verdict, so that one rank's failure here does not leave the others waiting in the training.
  MESHAE_RETURN_IF_ERROR(distributed::AllRanksOk(group, assembled, "assembling the training examples"));
  distributed::WarnIfOperatorsRecomputed(group, cache.stats().misses - misses_before, cache.options().disk_directory,
                                         "the training examples");
  return examples;
}

}  // namespace meshae
