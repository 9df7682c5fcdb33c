// A deterministic synthetic collection of deformable shapes with ground-truth correspondences: the built-in
// default data of meshae (real datasets cannot ship with it), and a source of test shapes.
//
// Each shape is a category (core/data/shape_families.h: worm, star, quadruped) in a pose drawn from the seed,
// tessellated independently of every other shape (its own vertex count and connectivity, from its own sample of
// the unit sphere, core/data/sphere_tessellation.h). Every vertex keeps its canonical sphere point, so the
// correspondence between any two shapes of a category is known exactly.
//
// On-disk layout written by WriteSyntheticCollection (the FAUST_r layout, plus canonical coordinates):
//   OUTDIR/collection.json       manifest: generator options, per category its template and pose-parameter
//                                names, per shape its name, category, template flag, vertex and face counts,
//                                tessellation seed, pose parameters (name -> value) and triangle quality.
//   OUTDIR/shapes/<name>.off     the mesh (OFF, 0-based vertex ids, faces counter-clockwise seen from outside).
//   OUTDIR/corres/<name>.vts     one line per landmark of the shape's category: the ONE-BASED id of the vertex
//                                of this mesh nearest to that landmark (measured on the rest pose). This is what
//                                FAUST_r's .vts files mean: there, row k of every remeshed shape is the vertex
//                                nearest to vertex k of the original FAUST template, so row k of any two files is
//                                a ground-truth pair. Here the landmarks (canonical/<category>_landmarks.txt),
//                                well-spaced points of the category's rest pose, play the template's part.
//   OUTDIR/canonical/<name>.txt  dense ground truth, one line per vertex: "ux uy uz rx ry rz", the vertex's
//                                canonical sphere point u and g_rest(u), its position on the category's rest pose.
//                                Nearest neighbours in the r columns give the dense map between two shapes.
//   OUTDIR/canonical/<category>_landmarks.txt  one line per landmark, same columns.
// Names are <category>_<three-digit index> (worm_007); index 000 of each category is its template, the rest pose.
// Every number reads back to the same double: OFF files carry 17 significant digits (WriteMesh), the other text
// files the shortest decimal string that round-trips.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/data/shape_families.h"
#include "core/data/sphere_tessellation.h"
#include "core/data/triangle_quality.h"
#include "core/mesh/tri_mesh.h"

namespace meshae {

struct SyntheticShape {
  std::string name;  // empty unless made by GenerateSyntheticCollection
  ShapePose pose;
  bool is_template = false;
  uint64_t tessellation_seed = 0;
  TriMesh mesh;
  VertexMatrix canonical;       // #V by 3: each vertex's canonical point on the unit sphere
  VertexMatrix canonical_rest;  // #V by 3: that point on the category's rest pose
  TriangleQuality quality;
  std::vector<int> landmark_to_vertex;  // 0-based, per category landmark; filled by GenerateSyntheticCollection

  ShapeCategory category() const { return pose.category; }
};

// One shape: `pose` tessellated with `num_vertices` vertices from the sample drawn with `tessellation_seed`. Two
// calls with the same pose and different seeds (or counts) give the same surface with different meshes.
// InvalidArgument for a malformed pose or fewer than 8 vertices; Internal if the mesh fails strict validation,
// which the tests rule out for the shipped categories.
absl::StatusOr<SyntheticShape> GenerateSyntheticShape(const ShapePose& pose, int num_vertices,
                                                      uint64_t tessellation_seed,
                                                      const SphereTessellationOptions& tessellation = {});

// Canonical landmarks of a category: `count` well-spaced points of its rest pose. They depend on the category and
// the count only, never on a collection's seed, so .vts files of different collections line up.
// InvalidArgument for fewer than 8.
struct CanonicalLandmarks {
  ShapeCategory category = ShapeCategory::kWorm;
  VertexMatrix sphere;  // count by 3, unit sphere
  VertexMatrix rest;    // count by 3, on the rest pose
};
absl::StatusOr<CanonicalLandmarks> MakeCanonicalLandmarks(ShapeCategory category, int count);

// For every landmark, the vertex of `shape` nearest to it on the rest pose (nearest on the rest surface rather
// than on the sphere: the sphere parameterisation is far from isometric along thin limbs).
std::vector<int> LandmarkVertices(const SyntheticShape& shape, const CanonicalLandmarks& landmarks);

// Dense ground truth between two shapes of one category, as a pull-back (docs/design.md section 2):
// target_to_source[v] = the vertex of `source` nearest to target vertex v on the rest pose.
struct GroundTruthMap {
  std::vector<int> target_to_source;
};
absl::StatusOr<GroundTruthMap> GroundTruthCorrespondence(const SyntheticShape& source,
                                                         const SyntheticShape& target);

struct SyntheticCollectionOptions {
  uint64_t seed = 1;
  std::vector<ShapeCategory> categories = AllShapeCategories();
  int shapes_per_category = 16;  // including the template: 3 x 16 = 48 shapes by default
  int min_vertices = 1000;       // each shape draws its own count uniformly from [min_vertices, max_vertices]
  int max_vertices = 4000;
  int template_vertices = 0;     // > 0: every template gets exactly this many vertices
  int num_landmarks = 1500;      // rows of every .vts file (at least 8)
  SphereTessellationOptions tessellation;
  int num_threads = 0;           // 0: one per hardware thread; the output does not depend on it
};

struct SyntheticCategory {
  ShapeCategory category = ShapeCategory::kWorm;
  int template_index = 0;  // into SyntheticCollection::shapes
  CanonicalLandmarks landmarks;
};

struct SyntheticCollection {
  SyntheticCollectionOptions options;
  std::vector<SyntheticCategory> categories;  // in the order of options.categories
  std::vector<SyntheticShape> shapes;         // grouped by category, template first
};

// Shape i of a category uses seeds derived from (options.seed, category, i) only, so a collection with fewer
// shapes or categories is a prefix/subset of a larger one with the same seed.
// InvalidArgument for inconsistent options (empty or repeated categories, vertex range, counts < 1).
absl::StatusOr<SyntheticCollection> GenerateSyntheticCollection(const SyntheticCollectionOptions& options = {});

// Writes the layout described at the top of this file under `output_dir` (created if missing; existing files of
// the same names are replaced). Same collection -> byte-identical files.
absl::Status WriteSyntheticCollection(const SyntheticCollection& collection, const std::string& output_dir);

// Reads back a .vts file: the one-based ids on disk become 0-based. InvalidArgument naming the line for anything
// that is not a positive integer, NotFound when the file is missing.
absl::StatusOr<std::vector<int>> ReadVtsFile(const std::string& path);

}  // namespace meshae
