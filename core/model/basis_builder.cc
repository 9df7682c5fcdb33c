#include "core/model/basis_builder.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/common/timer.h"
#include "core/common/utc_time.h"
#include "core/data/dataset_ground_truth.h"
#include "core/distributed/sharded_work.h"
#include "core/fmap/map_network.h"
#include "core/mesh/normalization.h"
#include "core/model/sharded_operators.h"

namespace meshae {
namespace {

absl::Status Report(const BasisBuildProgressCallback& progress, const char* stage, int64_t step, int64_t total,
                    const std::string& item) {
  if (!progress) return absl::OkStatus();
  return progress(BasisBuildProgress{stage, step, total, item});
}

// One network shape: the area-normalised mesh and its operators.
struct NetworkShape {
  int dataset_index = 0;
  bool is_template = false;
  TriMesh mesh;
  SimilarityTransform normalization;
  std::shared_ptr<const MeshOperators> ops;
};

absl::Status CheckOptions(const Dataset& dataset, const std::vector<int>& shapes, const BasisBuildOptions& options) {
  if (shapes.empty()) return absl::InvalidArgumentError("no shapes to build a latent basis from");
  MESHAE_RETURN_IF_ERROR(CheckBasisBuildOptions(options));
  std::set<int> seen;
  for (int s : shapes) {
    if (s < 0 || s >= static_cast<int>(dataset.shapes.size())) {
      return absl::InvalidArgumentError(
          absl::StrCat("shape index ", s, " outside [0, ", dataset.shapes.size(), ")"));
    }
    if (!seen.insert(s).second) {
      return absl::InvalidArgumentError(absl::StrCat("shape '", dataset.shapes[s].name, "' is listed twice"));
    }
  }
  if (options.maps == PointMapSource::kGroundTruth && dataset.ground_truth == GroundTruthKind::kNone) {
    return absl::FailedPreconditionError(absl::StrCat("dataset ", dataset.root,
                                                      " has no ground-truth correspondence; use axiomatic maps"));
  }
  return absl::OkStatus();
}

// The [-1,1] metric box of each category: over every dataset shape of the category, in file coordinates. Shapes
// outside the network (test shapes) count too: the paper's box is the dataset's.
absl::StatusOr<std::map<std::string, BoundingBox>> CategoryBoxes(const Dataset& dataset,
                                                                 const std::set<std::string>& categories,
                                                                 const std::map<int, VertexMatrix>& already_read,
                                                                 const MeshReadOptions& read_options) {
  std::map<std::string, BoundingBox> boxes;
  for (const std::string& name : categories) {
    MESHAE_ASSIGN_OR_RETURN(const DatasetCategory* category, dataset.Category(name));
    BoundingBox& box = boxes[name];
    for (int s : category->shapes) {
      if (auto it = already_read.find(s); it != already_read.end()) {
        box.Extend(it->second);
        continue;
      }
      absl::StatusOr<TriMesh> mesh = LoadShapeMesh(dataset, s, read_options);
      if (!mesh.ok()) return Annotate(mesh.status(), absl::StrCat("shape '", dataset.shapes[s].name, "'"));
      box.Extend(mesh->V);
    }
  }
  return boxes;
}

}  // namespace

const char* PointMapSourceName(PointMapSource source) {
  switch (source) {
    case PointMapSource::kGroundTruth:
      return "gt";
    case PointMapSource::kAxiomatic:
      return "axiomatic";
    case PointMapSource::kLearned:
      return "learned";
  }
  return "?";
}

absl::StatusOr<PointMapSource> ParsePointMapSource(std::string_view name) {
  if (name == "gt") return PointMapSource::kGroundTruth;
  if (name == "axiomatic") return PointMapSource::kAxiomatic;
  if (name == "learned") return PointMapSource::kLearned;
  return absl::InvalidArgumentError(absl::StrCat("unknown map source '", std::string(name.substr(0, 32)),
                                                 "'; expected gt, axiomatic or learned"));
}

MeshOperatorOptions NetworkShapeOperatorOptions(const BasisBuildOptions& options) {
  if (options.maps == PointMapSource::kLearned && options.matcher != nullptr) {
    // The matcher's operators (eigenpairs and gradients) cover what the axiomatic links need too.
    MeshOperatorOptions ops = options.matcher->OperatorOptions(options.learned_match, options.threads);
    ops.k_eig = std::max(ops.k_eig, options.k1);
    return ops;
  }
  if (options.maps == PointMapSource::kAxiomatic) {
    MeshOperatorOptions ops = MatchingOperatorOptions(options.match, options.threads);
    ops.k_eig = std::max(ops.k_eig, options.k1);
    return ops;
  }
  MeshOperatorOptions ops;
  ops.k_eig = options.k1;
  ops.eigensolver.threads = options.threads;
  ops.compute_gradients = false;  // the network needs only the eigenbasis
  return ops;
}

MeshOperatorOptions TemplateOperatorOptions(const BasisBuildOptions& options) {
  MeshOperatorOptions ops = MatchingOperatorOptions(options.match, options.threads);
  ops.k_eig = std::max({ops.k_eig, options.k1, options.template_k_eig});
  ops.compute_gradients = true;
  return ops;
}

absl::Status CheckBasisBuildOptions(const BasisBuildOptions& options) {
  MESHAE_RETURN_IF_ERROR(CheckBasisBuildSettings(options));
  if (options.maps == PointMapSource::kLearned && options.matcher == nullptr) {
    return absl::InvalidArgumentError("maps 'learned' needs a matcher (a matcher model by name or directory)");
  }
  return absl::OkStatus();
}

absl::Status CheckBasisBuildSettings(const BasisBuildOptions& options) {
  if (options.k1 < 1 || options.k2 < 1 || options.k2 > options.k1 || options.k1 > kMaxBasisSize) {
    return absl::InvalidArgumentError(absl::StrCat("need 1 <= k2 <= k1 <= ", kMaxBasisSize, ", got k1 = ", options.k1,
                                                   ", k2 = ", options.k2));
  }
  if (options.template_k_eig < options.k1) {
    return absl::InvalidArgumentError(absl::StrCat("template_k_eig ", options.template_k_eig, " is below k1 ",
                                                   options.k1));
  }
  if (options.threads < 1) return absl::InvalidArgumentError(absl::StrCat("threads ", options.threads, " < 1"));
  if (options.maps == PointMapSource::kLearned) MESHAE_RETURN_IF_ERROR(CheckLearnedMatchOptions(options.learned_match));
  return absl::OkStatus();
}

absl::StatusOr<BuiltBasis> BuildLatentBasis(const Dataset& dataset, const std::vector<int>& requested_shapes,
                                            const BasisBuildOptions& options,
                                            const BasisBuildProgressCallback& progress) {
  Stopwatch total_watch;
  MESHAE_RETURN_IF_ERROR(CheckOptions(dataset, requested_shapes, options));
  BuiltBasis built;
  BasisBuildReport& report = built.report;

  // Network shapes: the requested ones in order, then any missing template.
  std::vector<int> shapes = requested_shapes;
  std::set<std::string> category_names;
  for (int s : requested_shapes) category_names.insert(dataset.shapes[s].category);
  for (const std::string& name : category_names) {
    const int t = dataset.Category(name).value()->template_shape;
    if (std::find(shapes.begin(), shapes.end(), t) == shapes.end()) {
      shapes.push_back(t);
      report.added_templates.push_back(dataset.shapes[t].name);
    }
  }
  const int n = static_cast<int>(shapes.size());

  std::optional<OperatorCache> own_cache;
  OperatorCache* cache = options.cache;
  if (cache == nullptr) cache = &own_cache.emplace();
  const MeshOperatorOptions shape_ops = NetworkShapeOperatorOptions(options);
  const MeshOperatorOptions template_ops = TemplateOperatorOptions(options);

  // Data-parallel: each shape's operators once in the group, into the cache's shared disk tier; the loop below
  // then reads every shape's from there.
  distributed::DataParallelGroup* group = options.parallel.get();
  MESHAE_RETURN_IF_ERROR(ComputeShapeOperatorsAcrossRanks(
      group, dataset, shapes,
      [&](int shape) { return dataset.TemplateOf(shape) == shape ? template_ops : shape_ops; }, options.mesh_read,
      *cache,
      [&](int64_t step, int64_t total, const std::string& name) {
        return Report(progress, "operators", step, total, name);
      },
      "the map network's operators"));

  // Read, normalise and compute operators.
  const int64_t misses_before = cache->stats().misses;
  std::vector<NetworkShape> network(n);
  std::map<int, VertexMatrix> file_coordinates;  // for the metric boxes, so nothing is read twice
  Stopwatch watch;
  const absl::Status shapes_read = [&]() -> absl::Status {
    for (int i = 0; i < n; ++i) {
      const DatasetShape& shape = dataset.shapes[shapes[i]];
      if (group == nullptr) MESHAE_RETURN_IF_ERROR(Report(progress, "operators", i + 1, n, shape.name));
      NetworkShape& entry = network[i];
      entry.dataset_index = shapes[i];
      entry.is_template = dataset.TemplateOf(shapes[i]) == shapes[i];
      absl::StatusOr<TriMesh> mesh = LoadShapeMesh(dataset, shapes[i], options.mesh_read);
      if (!mesh.ok()) return Annotate(mesh.status(), absl::StrCat("shape '", shape.name, "'"));
      file_coordinates[shapes[i]] = mesh->V;
      absl::StatusOr<SimilarityTransform> normalization = NormalizeArea(*mesh);
      if (!normalization.ok()) return Annotate(normalization.status(), absl::StrCat("shape '", shape.name, "'"));
      const double read_done = watch.Lap();
      report.seconds.read += read_done;
      absl::StatusOr<std::shared_ptr<const MeshOperators>> ops =
          cache->GetOrCompute(*mesh, entry.is_template ? template_ops : shape_ops);
      if (!ops.ok()) return Annotate(ops.status(), absl::StrCat("operators of shape '", shape.name, "'"));
      report.seconds.operators += watch.Lap();
      entry.mesh = *std::move(mesh);
      entry.normalization = *normalization;
      entry.ops = *std::move(ops);
      report.shape_names.push_back(shape.name);
    }
    return absl::OkStatus();
  }();
  // Every rank's verdict, so that one rank's failure here does not leave the others waiting for its maps.
  MESHAE_RETURN_IF_ERROR(distributed::AllRanksOk(group, shapes_read, "reading the map network's shapes"));

  distributed::WarnIfOperatorsRecomputed(group, cache->stats().misses - misses_before,
                                         cache->options().disk_directory, "the map network");

  // The graph, on network indices.
  std::vector<std::string> categories(category_names.begin(), category_names.end());
  std::vector<int> shape_categories(n), category_templates(categories.size(), -1);
  for (int i = 0; i < n; ++i) {
    const std::string& name = dataset.shapes[shapes[i]].category;
    const int c = static_cast<int>(std::find(categories.begin(), categories.end(), name) - categories.begin());
    shape_categories[i] = c;
    if (network[i].is_template) category_templates[c] = i;
  }
  MESHAE_ASSIGN_OR_RETURN(std::vector<MapNetworkEdge> edges,
                          BuildMapNetworkEdges(shape_categories, category_templates));
  report.edges = static_cast<int>(edges.size());

  // Point maps: edge i -> j needs the pull-back T_ji (length #V_j, vertices of i).
  std::vector<MapNetworkShape> network_shapes(n);
  for (int i = 0; i < n; ++i) network_shapes[i] = {&network[i].ops->evecs, &network[i].ops->mass};
  enum class EdgeMaps { kGroundTruth, kLearned, kAxiomatic };
  const auto edge_maps = [&](const MapNetworkEdge& edge) {
    const bool same_category = shape_categories[edge.source] == shape_categories[edge.target];
    if (options.maps == PointMapSource::kGroundTruth && same_category) return EdgeMaps::kGroundTruth;
    if (options.maps == PointMapSource::kLearned && same_category) return EdgeMaps::kLearned;
    return EdgeMaps::kAxiomatic;
  };
  for (const MapNetworkEdge& edge : edges) {
    switch (edge_maps(edge)) {
      case EdgeMaps::kGroundTruth: ++report.ground_truth_edges; break;
      case EdgeMaps::kLearned: ++report.learned_edges; break;
      case EdgeMaps::kAxiomatic: ++report.axiomatic_edges; break;
    }
  }
  int64_t edge_step = 0;
  const int64_t edges_here = distributed::ItemsOfThisRank(group, report.edges);
  const PointMapProvider compute_map = [&](const MapNetworkEdge& edge) -> absl::StatusOr<std::vector<int>> {
    const NetworkShape& source = network[edge.source];
    const NetworkShape& target = network[edge.target];
    const std::string label = absl::StrCat(report.shape_names[edge.source], " -> ", report.shape_names[edge.target]);
    MESHAE_RETURN_IF_ERROR(Report(progress, "maps", ++edge_step, edges_here, label));
    switch (edge_maps(edge)) {
      case EdgeMaps::kGroundTruth:
        return DenseGroundTruthMap(dataset, target.dataset_index, source.dataset_index, target.mesh, source.mesh);
      case EdgeMaps::kLearned: {
        LearnedMatchOptions learned = options.learned_match;
        learned.cancel = options.match.cancel;
        learned.raw_map = false;
        MESHAE_ASSIGN_OR_RETURN(LearnedMatch match,
                                options.matcher->Match(source.mesh, *source.ops, target.mesh, *target.ops, learned));
        return std::move(match.target_to_source);
      }
      case EdgeMaps::kAxiomatic:
        break;
    }
    MESHAE_ASSIGN_OR_RETURN(AxiomaticMatch match,
                            MatchAxiomatic(source.mesh, *source.ops, target.mesh, *target.ops, options.match));
    return std::move(match.target_to_source);
  };
  // Data-parallel: each edge's map on one rank, every map on every rank (a few hundred kilobytes per edge at
  // most), so that the ranks' bases are built from the same maps.
  std::vector<std::string> shared_maps;
  std::map<std::pair<int, int>, size_t> edge_index;
  if (group != nullptr) {
    for (size_t e = 0; e < edges.size(); ++e) edge_index[{edges[e].source, edges[e].target}] = e;
    MESHAE_ASSIGN_OR_RETURN(shared_maps,
                            distributed::ComputeItemsAcrossRanks(
                                group, report.edges,
                                [&](int64_t e) -> absl::StatusOr<std::string> {
                                  MESHAE_ASSIGN_OR_RETURN(std::vector<int> map, compute_map(edges[e]));
                                  return distributed::PackIndices({std::move(map)});
                                },
                                "the map network's point maps"));
  }
  const PointMapProvider maps = [&](const MapNetworkEdge& edge) -> absl::StatusOr<std::vector<int>> {
    if (group == nullptr) return compute_map(edge);
    MESHAE_ASSIGN_OR_RETURN(std::vector<std::vector<int>> map,
                            distributed::UnpackIndices(shared_maps[edge_index.at({edge.source, edge.target})], 1));
    return std::move(map.front());
  };
  MESHAE_ASSIGN_OR_RETURN(const MapNetwork map_network,
                          MapNetwork::FromPointMaps(network_shapes, edges, options.k1, maps));
  report.seconds.maps = watch.Lap();

  MESHAE_RETURN_IF_ERROR(Report(progress, "basis", 1, 1, absl::StrCat(n, " shapes")));
  std::vector<Eigen::VectorXd> eigenvalues(n);
  for (int i = 0; i < n; ++i) eigenvalues[i] = network[i].ops->evals.head(options.k1);
  LatentBasisOptions latent = options.latent;
  latent.k1 = options.k1;
  latent.k2 = options.k2;
  MESHAE_ASSIGN_OR_RETURN(LatentBasis basis,
                          options.align_categories
                              ? ComputeLatentBasis(map_network, eigenvalues, shape_categories, latent)
                              : ComputeLatentBasis(map_network, eigenvalues, latent));
  report.seconds.basis = watch.Lap();
  report.consistency_error = basis.consistency_error;
  report.clb_constraint_error = basis.clb.constraint_error;
  report.w_eigenvalues = basis.clb.w_eigenvalues;
  report.dense_solve = basis.clb.dense;
  report.category_aligned = options.align_categories && categories.size() > 1;

  MESHAE_ASSIGN_OR_RETURN(const auto boxes,
                          CategoryBoxes(dataset, category_names, file_coordinates, options.mesh_read));
  SavedBasis& saved = built.basis;
  saved.config.k1 = options.k1;
  saved.config.k2 = options.k2;
  saved.config.maps = PointMapSourceName(options.maps);
  saved.config.dataset = std::filesystem::path(dataset.root).lexically_normal().filename().string();
  if (saved.config.dataset.empty()) {
    saved.config.dataset = std::filesystem::path(dataset.root).lexically_normal().parent_path().filename().string();
  }
  saved.config.num_shapes = n;
  saved.config.num_edges = report.edges;
  saved.config.consistency_error = basis.consistency_error;
  saved.config.clb_constraint_error = basis.clb.constraint_error;
  saved.config.created_utc = UtcTimestamp();
  saved.limit_eigenvalues = basis.cclb.limit_eigenvalues;
  for (size_t c = 0; c < categories.size(); ++c) {
    const int i = category_templates[c];
    BasisTemplate t;
    t.category = categories[c];
    t.shape_name = report.shape_names[i];
    t.normalization = network[i].normalization;
    t.metric_box = boxes.at(categories[c]);
    t.mesh = network[i].mesh;
    t.operators = *network[i].ops;
    t.Ytilde = basis.cclb.Ytilde[i];
    saved.templates.push_back(std::move(t));
  }
  MESHAE_RETURN_IF_ERROR(CheckSavedBasis(saved));
  report.seconds.total = total_watch.Seconds();
  return built;
}

}  // namespace meshae
