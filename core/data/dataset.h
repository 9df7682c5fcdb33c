// A shape collection on disk, described without reading its meshes: the shapes (name, file, category), the
// categories (each with a template shape), named train/test splits, and how ground-truth correspondence is given.
// Meshes are read lazily (LoadShapeMesh); ground truth becomes dense maps in core/data/dataset_ground_truth.h.
//
// LoadDataset recognises these layouts (checked in this order):
//   manifest        DIR/meshae_dataset.json exists: see "Manifest format" below. It either describes the data
//                   completely ("shapes" given) or adjusts the layout detected from the rest of the directory.
//   synthetic       DIR/collection.json (core/data/synthetic_collection.h): categories and templates from it;
//                   ground truth from canonical/<name>.txt when present (exact, dense), else corres/<name>.vts.
//   faust_r         DIR/shapes/*.off (+ corres/<name>.vts, one-based, row k of every file the same point,
//                   + test_pairs.txt). One category, named after DIR. Template: the first training shape (the
//                   lowest-numbered), tr_reg_000 for FAUST_r.
//   gallop          one subfolder per category holding its meshes (gallop-NN.obj); category = folder name, shape
//                   name = "<folder>_<file stem>". Template: frame 00 (the lowest frame) of each category. Ground
//                   truth within a category is the identity (same connectivity and vertex order).
//   flat            mesh files directly in DIR (camel_remeshed): category = the file stem up to its first '-',
//                   '_' or digit ("camel-gallop-01" -> "camel"); template: the first shape of the category by
//                   name; no ground truth.
//
// Splits (train/test lists of shape indices). Every dataset has "all" (everything train, nothing test). Besides:
//   unknown-individuals  numbered shapes (faust_r, id = trailing number of the name): subject = id div 10;
//                        subjects 0..7 train, 8..9 test (FAUST_r: shapes 0..79 / 80..99).
//   unknown-poses        numbered shapes: pose = id mod 10; poses 0..7 train, 8..9 test.
//   frames               gallop: frame = trailing number; frames 0..33 train, 34..47 test, per category.
//   default              synthetic: per category the template and the first 75% (rounded up) of the shapes in
//                        manifest order train, the rest test.
// The first split listed in Dataset::splits is the dataset's default (the paper's: unknown-individuals for
// faust_r, frames for gallop, default for synthetic, all otherwise) unless a manifest names another.
//
// Manifest format (DIR/meshae_dataset.json; every key optional unless said otherwise; paths relative to DIR):
//   {
//     "format": "meshae-dataset",            // required, with "format_version": 1
//     "format_version": 1,
//     "layout": "faust_r",                   // start from this layout (faust_r, gallop, flat, synthetic);
//                                            // "none": only this file; omitted: "none" when "shapes" is
//                                            // given, else the detected layout
//     "shapes": [                            // replaces the detected shapes, their splits and ground truth
//                                            // when given (required for "none")
//       {"name": "a", "mesh": "meshes/a.ply", "category": "dog",
//        "correspondences": "corres/a.vts"}  // optional per shape: a .vts file (see vts_index_base)
//     ],
//     "categories": [{"name": "dog", "template": "a"}],   // sets (or overrides) a category's template;
//                                            // others keep the detected one (with "shapes": the category's
//                                            // lowest-numbered shape, else its first)
//     "ground_truth": "vts",                 // vts | identity | canonical | none
//     "vts_index_base": 1,                   // 0 or 1 (default 1, FAUST_r's convention)
//     "splits": {"mine": {"train": ["a"], "test": ["b"]}},   // added, or replacing a detected split of that name
//     "default_split": "mine",
//     "test_pairs": "test_pairs.txt"         // lines "source_name target_name"
//   }
// Unknown keys are refused (a misspelt key must not be silently ignored).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/tri_mesh.h"

namespace meshae {

enum class DatasetLayout { kManifest, kSynthetic, kFaustR, kGallop, kFlat };
const char* DatasetLayoutName(DatasetLayout layout);  // "manifest", "synthetic", "faust_r", "gallop", "flat"

enum class GroundTruthKind {
  kNone,       // no correspondence known (camel_remeshed)
  kVtsRows,    // per shape a .vts file; row k of any two files of a category is a corresponding pair
  kIdentity,   // same vertex order within a category (gallop)
  kCanonical,  // synthetic: canonical/<name>.txt rest-pose coordinates per vertex, dense and exact
};
const char* GroundTruthKindName(GroundTruthKind kind);  // "none", "vts", "identity", "canonical"

struct DatasetShape {
  std::string name;             // unique within the dataset
  std::string mesh_path;        // full path (DIR joined with the relative path)
  std::string category;
  std::string vts_path;         // kVtsRows: the shape's .vts file (may be missing on disk: NotFound on use)
  std::string canonical_path;   // kCanonical: the shape's canonical/<name>.txt
  std::optional<int> number;    // trailing number of the file stem (tr_reg_042 -> 42, gallop-07 -> 7)
};

struct DatasetCategory {
  std::string name;
  int template_shape = 0;   // index into Dataset::shapes
  std::vector<int> shapes;  // indices into Dataset::shapes, in dataset order
};

struct DatasetSplit {
  std::string name;
  std::vector<int> train;  // indices into Dataset::shapes, ascending
  std::vector<int> test;
};

struct Dataset {
  std::string root;
  DatasetLayout layout = DatasetLayout::kFlat;
  GroundTruthKind ground_truth = GroundTruthKind::kNone;
  int vts_index_base = 1;
  std::vector<DatasetShape> shapes;
  std::vector<DatasetCategory> categories;
  std::vector<DatasetSplit> splits;  // the first is the default
  std::string test_pairs_path;       // empty when the dataset has none

  // NotFound naming the shape.
  absl::StatusOr<int> ShapeIndex(const std::string& name) const;
  // InvalidArgument listing this dataset's split names when `name` is not one of them.
  absl::StatusOr<const DatasetSplit*> Split(const std::string& name) const;
  std::vector<std::string> SplitNames() const;
  // NotFound naming the category.
  absl::StatusOr<const DatasetCategory*> Category(const std::string& name) const;
  // The category (and so the template) of shape `shape`; the shape index must be valid.
  const DatasetCategory& CategoryOf(int shape) const;
  int TemplateOf(int shape) const { return CategoryOf(shape).template_shape; }
};

struct DatasetLoadOptions {
  int64_t max_manifest_bytes = int64_t{64} << 20;  // meshae_dataset.json and collection.json
  int64_t max_shapes = 1 << 20;                    // refuse directories listing more (ResourceExhausted)
};

// Reads directory listings and the manifest only; no mesh or correspondence file is opened.
// NotFound naming the path for a missing directory; InvalidArgument for a directory that matches no layout, a
// malformed manifest (naming the file and the key), duplicate shape names, or a template outside its category.
absl::StatusOr<Dataset> LoadDataset(const std::string& path, const DatasetLoadOptions& options = {});

// ReadMesh of shape `shape` (OutOfRange for a bad index).
absl::StatusOr<TriMesh> LoadShapeMesh(const Dataset& dataset, int shape, const MeshReadOptions& options = {});

// The paper's split rules on shape numbers, apart from any directory (also used by LoadDataset).
// FAUST: subject = number div 10, pose = number mod 10.
bool IsTrainUnknownIndividuals(int number);  // subject 0..7
bool IsTrainUnknownPoses(int number);        // pose 0..7
bool IsTrainFrame(int number);               // frame 0..33

// Trailing decimal number of a file stem ("tr_reg_042" -> 42, "gallop-07" -> 7, "mesh" -> nullopt).
std::optional<int> TrailingNumber(const std::string& stem);

struct ShapePair {
  std::string source;
  std::string target;
};

struct TestPairsOptions {
  int64_t max_file_bytes = int64_t{16} << 20;
};

// The dataset's test pairs (test_pairs.txt: "source target" per line, whitespace separated, blank lines and
// lines starting with '#' skipped). NotFound when the dataset has no pairs file or it is missing; InvalidArgument
// naming file and line for a malformed line or a name that is not a shape of the dataset.
absl::StatusOr<std::vector<ShapePair>> LoadTestPairs(const Dataset& dataset, const TestPairsOptions& options = {});

}  // namespace meshae
