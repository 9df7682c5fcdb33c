#include "core/data/synthetic_collection.h"

#include <algorithm>
#include <atomic>
#include <set>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/status_macros.h"
#include "core/data/deterministic_random.h"
#include "core/mesh/validation.h"

namespace meshae {
namespace {

// Stream ids for DeriveSeed: one per purpose, so that adding a purpose never shifts the others.
enum SeedStream : uint64_t {
  kPoseStream = 1,
  kVertexCountStream = 2,
  kTessellationStream = 3,
};
constexpr uint64_t kLandmarkSeed = 0x6c616e646d61726bULL;  // fixed: landmarks never depend on a collection seed

using RowMajorX3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

// For every row of `queries`, the index of the nearest row of `points` (ties: the lowest index). Brute force
// through one matrix product per block of queries: |q - p|^2 = |q|^2 - 2 q.p + |p|^2, and |q|^2 does not change
// the argmin. A few thousand points per shape make this faster than building a spatial index.
std::vector<int> NearestRows(const RowMajorX3& queries, const RowMajorX3& points) {
  std::vector<int> nearest(queries.rows(), 0);
  if (points.rows() == 0) return nearest;
  const Eigen::VectorXd point_norms = points.rowwise().squaredNorm();
  constexpr int64_t kBlock = 256;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> scores;  // rows are scanned
  for (int64_t begin = 0; begin < queries.rows(); begin += kBlock) {
    const int64_t rows = std::min(kBlock, queries.rows() - begin);
    scores.noalias() = -2.0 * queries.middleRows(begin, rows) * points.transpose();
    scores.rowwise() += point_norms.transpose();
    for (int64_t r = 0; r < rows; ++r) {
      Eigen::Index best;
      scores.row(r).minCoeff(&best);
      nearest[begin + r] = static_cast<int>(best);
    }
  }
  return nearest;
}

absl::Status CheckOptions(const SyntheticCollectionOptions& options) {
  if (options.categories.empty()) return absl::InvalidArgumentError("no shape categories requested");
  std::set<ShapeCategory> seen;
  for (ShapeCategory category : options.categories) {
    if (!seen.insert(category).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("shape category ", ShapeCategoryName(category), " requested twice"));
    }
  }
  if (options.shapes_per_category < 1 || options.shapes_per_category > 1000) {
    return absl::InvalidArgumentError(
        absl::StrCat("shapes_per_category must be in [1, 1000] (names have three digits), got ",
                     options.shapes_per_category));
  }
  if (options.min_vertices < 8 || options.max_vertices < options.min_vertices) {
    return absl::InvalidArgumentError(absl::StrCat("vertex range must satisfy 8 <= min <= max, got [",
                                                   options.min_vertices, ", ", options.max_vertices, "]"));
  }
  if (options.template_vertices != 0 && options.template_vertices < 8) {
    return absl::InvalidArgumentError(
        absl::StrCat("template_vertices must be 0 (drawn) or at least 8, got ", options.template_vertices));
  }
  if (options.num_landmarks < 8) {
    return absl::InvalidArgumentError(absl::StrCat("num_landmarks must be at least 8, got ", options.num_landmarks));
  }
  return absl::OkStatus();
}

// What one shape of a collection is made of, derived from the collection seed alone.
struct ShapeRecipe {
  std::string name;
  ShapePose pose;
  bool is_template = false;
  int num_vertices = 0;
  uint64_t tessellation_seed = 0;
};

ShapeRecipe MakeRecipe(const SyntheticCollectionOptions& options, ShapeCategory category, int index) {
  const uint64_t shape_seed =
      DeriveSeed(DeriveSeed(options.seed, static_cast<uint64_t>(category)), static_cast<uint64_t>(index));
  ShapeRecipe recipe;
  recipe.name = absl::StrFormat("%s_%03d", ShapeCategoryName(category), index);
  recipe.is_template = index == 0;
  recipe.pose = recipe.is_template ? RestPose(category)
                                   : RandomPose(category, DeriveSeed(shape_seed, kPoseStream));
  DeterministicRandom count_random(DeriveSeed(shape_seed, kVertexCountStream));
  recipe.num_vertices = count_random.UniformInt(options.min_vertices, options.max_vertices);
  if (recipe.is_template && options.template_vertices > 0) recipe.num_vertices = options.template_vertices;
  recipe.tessellation_seed = DeriveSeed(shape_seed, kTessellationStream);
  return recipe;
}

// Runs work(i) for i in [0, count) on up to `num_threads` threads; returns the error of the lowest failing i.
template <typename Work>
absl::Status ParallelFor(int count, int num_threads, const Work& work) {
  std::vector<absl::Status> status(count);
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int i = next++; i < count; i = next++) status[i] = work(i);
  };
  const int threads = std::clamp(num_threads, 1, std::max(1, count));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& thread : pool) thread.join();
  for (const absl::Status& s : status) MESHAE_RETURN_IF_ERROR(s);
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<SyntheticShape> GenerateSyntheticShape(const ShapePose& pose, int num_vertices,
                                                      uint64_t tessellation_seed,
                                                      const SphereTessellationOptions& tessellation) {
  MESHAE_ASSIGN_OR_RETURN(const PosedShapeMap posed, PosedShapeMap::Create(pose));
  MESHAE_ASSIGN_OR_RETURN(const PosedShapeMap rest, PosedShapeMap::Create(RestPose(pose.category)));
  MESHAE_ASSIGN_OR_RETURN(
      SphereTessellation tess,
      TessellateSphereMap([&posed](const Eigen::Vector3d& u) { return posed.Map(u); }, num_vertices,
                          tessellation_seed, tessellation));
  MeshReport report;
  if (absl::Status valid = ValidateMesh(tess.mesh, ValidationPolicy::Strict(), &report); !valid.ok()) {
    return absl::InternalError(absl::StrCat("synthetic ", ShapeCategoryName(pose.category), " with ",
                                            num_vertices, " vertices (seed ", tessellation_seed,
                                            ") fails strict validation: ", valid.message()));
  }
  SyntheticShape shape;
  shape.pose = pose;
  shape.tessellation_seed = tessellation_seed;
  shape.canonical = std::move(tess.sphere_points);
  shape.mesh = std::move(tess.mesh);
  shape.canonical_rest.resize(shape.canonical.rows(), 3);
  for (int64_t v = 0; v < shape.canonical.rows(); ++v) {
    shape.canonical_rest.row(v) = rest.Map(shape.canonical.row(v).transpose()).transpose();
  }
  shape.quality = MeasureTriangleQuality(shape.mesh);
  return shape;
}

absl::StatusOr<CanonicalLandmarks> MakeCanonicalLandmarks(ShapeCategory category, int count) {
  if (count < 8) {
    return absl::InvalidArgumentError(absl::StrCat("need at least 8 canonical landmarks, got ", count));
  }
  MESHAE_ASSIGN_OR_RETURN(const PosedShapeMap rest, PosedShapeMap::Create(RestPose(category)));
  MESHAE_ASSIGN_OR_RETURN(
      SphereTessellation tess,
      TessellateSphereMap([&rest](const Eigen::Vector3d& u) { return rest.Map(u); }, count,
                          DeriveSeed(kLandmarkSeed, static_cast<uint64_t>(category))));
  CanonicalLandmarks landmarks;
  landmarks.category = category;
  landmarks.sphere = std::move(tess.sphere_points);
  landmarks.rest = std::move(tess.mesh.V);
  return landmarks;
}

std::vector<int> LandmarkVertices(const SyntheticShape& shape, const CanonicalLandmarks& landmarks) {
  return NearestRows(landmarks.rest, shape.canonical_rest);
}

absl::StatusOr<GroundTruthMap> GroundTruthCorrespondence(const SyntheticShape& source,
                                                         const SyntheticShape& target) {
  if (source.category() != target.category()) {
    return absl::InvalidArgumentError(absl::StrCat("no ground truth between a ", ShapeCategoryName(source.category()),
                                                   " and a ", ShapeCategoryName(target.category())));
  }
  GroundTruthMap map;
  map.target_to_source = NearestRows(target.canonical_rest, source.canonical_rest);
  return map;
}

absl::StatusOr<SyntheticCollection> GenerateSyntheticCollection(const SyntheticCollectionOptions& options) {
  MESHAE_RETURN_IF_ERROR(CheckOptions(options));
  SyntheticCollection collection;
  collection.options = options;
  std::vector<ShapeRecipe> recipes;
  for (ShapeCategory category : options.categories) {
    SyntheticCategory entry;
    entry.category = category;
    entry.template_index = static_cast<int>(recipes.size());
    collection.categories.push_back(std::move(entry));
    for (int i = 0; i < options.shapes_per_category; ++i) recipes.push_back(MakeRecipe(options, category, i));
  }
  const int num_shapes = static_cast<int>(recipes.size());
  const int num_categories = static_cast<int>(collection.categories.size());
  const int threads = options.num_threads > 0
                          ? options.num_threads
                          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));

  // Landmarks and shapes are independent jobs; landmarks first so the pool starts on them.
  collection.shapes.resize(num_shapes);
  MESHAE_RETURN_IF_ERROR(ParallelFor(num_categories + num_shapes, threads, [&](int job) -> absl::Status {
    if (job < num_categories) {
      SyntheticCategory& category = collection.categories[job];
      MESHAE_ASSIGN_OR_RETURN(category.landmarks, MakeCanonicalLandmarks(category.category, options.num_landmarks));
      return absl::OkStatus();
    }
    const ShapeRecipe& recipe = recipes[job - num_categories];
    MESHAE_ASSIGN_OR_RETURN(SyntheticShape shape, GenerateSyntheticShape(recipe.pose, recipe.num_vertices,
                                                                         recipe.tessellation_seed,
                                                                         options.tessellation));
    shape.name = recipe.name;
    shape.is_template = recipe.is_template;
    collection.shapes[job - num_categories] = std::move(shape);
    return absl::OkStatus();
  }));
  for (const SyntheticCategory& category : collection.categories) {
    for (int i = 0; i < options.shapes_per_category; ++i) {
      SyntheticShape& shape = collection.shapes[category.template_index + i];
      shape.landmark_to_vertex = LandmarkVertices(shape, category.landmarks);
    }
  }
  return collection;
}

}  // namespace meshae
