// Layout detection, splits and the Dataset accessors (core/data/dataset.h). Only directory listings, stat calls
// and the small JSON manifests are read here, so even a 144-mesh GALLOP folder loads quickly (docs/benchmarks.md,
// "Figures recorded from earlier measurements"), and callers read the meshes they need.
#include "core/data/dataset.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "core/common/file_util.h"
#include "core/common/status_macros.h"
#include "core/data/dataset_internal.h"

namespace meshae {

namespace fs = std::filesystem;
using dataset_internal::AllSplit;
using dataset_internal::BuildCategories;
using dataset_internal::RuleSplit;

const char* DatasetLayoutName(DatasetLayout layout) {
  switch (layout) {
    case DatasetLayout::kManifest: return "manifest";
    case DatasetLayout::kSynthetic: return "synthetic";
    case DatasetLayout::kFaustR: return "faust_r";
    case DatasetLayout::kGallop: return "gallop";
    case DatasetLayout::kFlat: return "flat";
  }
  return "unknown";
}

const char* GroundTruthKindName(GroundTruthKind kind) {
  switch (kind) {
    case GroundTruthKind::kNone: return "none";
    case GroundTruthKind::kVtsRows: return "vts";
    case GroundTruthKind::kIdentity: return "identity";
    case GroundTruthKind::kCanonical: return "canonical";
  }
  return "unknown";
}

bool IsTrainUnknownIndividuals(int number) { return number / 10 <= 7; }
bool IsTrainUnknownPoses(int number) { return number % 10 <= 7; }
bool IsTrainFrame(int number) { return number <= 33; }

std::optional<int> TrailingNumber(const std::string& stem) {
  size_t begin = stem.size();
  while (begin > 0 && std::isdigit(static_cast<unsigned char>(stem[begin - 1]))) --begin;
  // More than 9 digits cannot be a frame or FAUST id and would overflow int.
  if (begin == stem.size() || stem.size() - begin > 9) return std::nullopt;
  return std::stoi(stem.substr(begin));
}

absl::StatusOr<int> Dataset::ShapeIndex(const std::string& name) const {
  for (size_t i = 0; i < shapes.size(); ++i) {
    if (shapes[i].name == name) return static_cast<int>(i);
  }
  return absl::NotFoundError(absl::StrCat("no shape named '", name, "' in dataset ", root));
}

std::vector<std::string> Dataset::SplitNames() const {
  std::vector<std::string> names;
  for (const DatasetSplit& split : splits) names.push_back(split.name);
  return names;
}

absl::StatusOr<const DatasetSplit*> Dataset::Split(const std::string& name) const {
  for (const DatasetSplit& split : splits) {
    if (split.name == name) return &split;
  }
  return absl::InvalidArgumentError(absl::StrCat("unknown split '", name, "' for dataset ", root, " (layout ",
                                                 DatasetLayoutName(layout), "); valid splits: ",
                                                 absl::StrJoin(SplitNames(), ", ")));
}

absl::StatusOr<const DatasetCategory*> Dataset::Category(const std::string& name) const {
  for (const DatasetCategory& category : categories) {
    if (category.name == name) return &category;
  }
  return absl::NotFoundError(absl::StrCat("no category named '", name, "' in dataset ", root));
}

const DatasetCategory& Dataset::CategoryOf(int shape) const {
  const std::string& name = shapes.at(shape).category;
  for (const DatasetCategory& category : categories) {
    if (category.name == name) return category;
  }
  // BuildCategories gives every shape's category an entry; reaching here is a broken invariant.
  return categories.at(categories.size());
}

absl::StatusOr<TriMesh> LoadShapeMesh(const Dataset& dataset, int shape, const MeshReadOptions& options) {
  if (shape < 0 || shape >= static_cast<int>(dataset.shapes.size())) {
    return absl::OutOfRangeError(
        absl::StrCat("shape index ", shape, " outside [0, ", dataset.shapes.size(), ") of dataset ", dataset.root));
  }
  return ReadMesh(dataset.shapes[shape].mesh_path, options);
}

namespace dataset_internal {

absl::Status BuildCategories(Dataset& dataset, const std::map<std::string, std::string>& templates) {
  dataset.categories.clear();
  std::map<std::string, int> index_of;
  for (size_t s = 0; s < dataset.shapes.size(); ++s) {
    const std::string& name = dataset.shapes[s].category;
    auto [it, inserted] = index_of.emplace(name, static_cast<int>(dataset.categories.size()));
    if (inserted) dataset.categories.push_back(DatasetCategory{name, static_cast<int>(s), {}});
    dataset.categories[it->second].shapes.push_back(static_cast<int>(s));
  }
  for (DatasetCategory& category : dataset.categories) {
    auto named = templates.find(category.name);
    if (named != templates.end()) {
      auto found = std::find_if(category.shapes.begin(), category.shapes.end(),
                                [&](int s) { return dataset.shapes[s].name == named->second; });
      if (found == category.shapes.end()) {
        return absl::InvalidArgumentError(absl::StrCat("template '", named->second, "' of category '",
                                                       category.name, "' is not a shape of that category in ",
                                                       dataset.root));
      }
      category.template_shape = *found;
      continue;
    }
    // Lowest number: tr_reg_000 for FAUST_r (the first shape of the first training subject), gallop-00 per animal.
    category.template_shape = category.shapes.front();
    for (int s : category.shapes) {
      const std::optional<int>& n = dataset.shapes[s].number;
      const std::optional<int>& best = dataset.shapes[category.template_shape].number;
      if (n && (!best || *n < *best)) category.template_shape = s;
    }
  }
  for (const auto& [name, shape] : templates) {
    if (!index_of.count(name)) {
      return absl::InvalidArgumentError(
          absl::StrCat("a template is given for category '", name, "', which has no shapes in ", dataset.root));
    }
  }
  return absl::OkStatus();
}

DatasetSplit RuleSplit(const Dataset& dataset, const std::string& name, const std::function<bool(int)>& is_train) {
  DatasetSplit split{name, {}, {}};
  for (int s = 0; s < static_cast<int>(dataset.shapes.size()); ++s) {
    (is_train(s) ? split.train : split.test).push_back(s);
  }
  return split;
}

DatasetSplit AllSplit(const Dataset& dataset) {
  return RuleSplit(dataset, "all", [](int) { return true; });
}

}  // namespace dataset_internal

namespace {

bool IsMeshFile(const fs::path& path) {
  if (!path.has_extension()) return false;
  const std::string ext = absl::AsciiStrToLower(path.extension().string());
  for (const std::string& supported : SupportedMeshExtensions()) {
    if (ext == supported) return true;
  }
  return false;
}

bool IsHidden(const fs::path& path) { return absl::StartsWith(path.filename().string(), "."); }

// Regular mesh files directly in `dir`, sorted by name so that the shape order never depends on the file system.
absl::StatusOr<std::vector<fs::path>> ListMeshFiles(const fs::path& dir, const DatasetLoadOptions& options) {
  std::vector<fs::path> files;
  std::error_code error;
  for (fs::directory_iterator it(dir, error), end; !error && it != end; it.increment(error)) {
    if (IsHidden(it->path()) || !it->is_regular_file(error) || !IsMeshFile(it->path())) continue;
    files.push_back(it->path());
    if (static_cast<int64_t>(files.size()) > options.max_shapes) {
      return absl::ResourceExhaustedError(
          absl::StrCat(dir.string(), " holds more than ", options.max_shapes, " mesh files"));
    }
  }
  if (error) return absl::InternalError(absl::StrCat("cannot list ", dir.string(), ": ", error.message()));
  std::sort(files.begin(), files.end());
  return files;
}

absl::StatusOr<std::vector<fs::path>> ListSubdirectories(const fs::path& dir) {
  std::vector<fs::path> dirs;
  std::error_code error;
  for (fs::directory_iterator it(dir, error), end; !error && it != end; it.increment(error)) {
    if (!IsHidden(it->path()) && it->is_directory(error)) dirs.push_back(it->path());
  }
  if (error) return absl::InternalError(absl::StrCat("cannot list ", dir.string(), ": ", error.message()));
  std::sort(dirs.begin(), dirs.end());
  return dirs;
}

// Appends one shape per file; two files with the same stem (a.off and a.ply) would make names ambiguous.
absl::Status AddShapes(const std::vector<fs::path>& files, const std::string& category, const std::string& prefix,
                       Dataset& dataset) {
  std::set<std::string> seen;
  for (const DatasetShape& shape : dataset.shapes) seen.insert(shape.name);
  for (const fs::path& file : files) {
    DatasetShape shape;
    const std::string stem = file.stem().string();
    shape.name = prefix + stem;
    if (!seen.insert(shape.name).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("two mesh files give the shape name '", shape.name, "' in ", file.parent_path().string()));
    }
    shape.mesh_path = file.string();
    shape.category = category;
    shape.number = TrailingNumber(stem);
    dataset.shapes.push_back(std::move(shape));
  }
  return absl::OkStatus();
}

bool AllNumbered(const Dataset& dataset) {
  return !dataset.shapes.empty() && std::all_of(dataset.shapes.begin(), dataset.shapes.end(),
                                                [](const DatasetShape& s) { return s.number.has_value(); });
}

std::string DirectoryName(const fs::path& root) {
  fs::path normal = root.lexically_normal();
  if (normal.filename().empty()) normal = normal.parent_path();
  std::string name = normal.filename().string();
  return name.empty() || name == "." || name == ".." ? "shapes" : name;
}

absl::StatusOr<Dataset> LoadFaustStyle(const fs::path& root, const DatasetLoadOptions& options) {
  Dataset dataset;
  dataset.root = root.string();
  dataset.layout = DatasetLayout::kFaustR;
  MESHAE_ASSIGN_OR_RETURN(const std::vector<fs::path> files, ListMeshFiles(root / "shapes", options));
  if (files.empty()) {
    return absl::InvalidArgumentError(absl::StrCat((root / "shapes").string(), " holds no mesh files"));
  }
  MESHAE_RETURN_IF_ERROR(AddShapes(files, DirectoryName(root), "", dataset));
  if (fs::is_directory(root / "corres")) {
    dataset.ground_truth = GroundTruthKind::kVtsRows;
    for (DatasetShape& shape : dataset.shapes) shape.vts_path = (root / "corres" / (shape.name + ".vts")).string();
  }
  if (fs::is_regular_file(root / "test_pairs.txt")) dataset.test_pairs_path = (root / "test_pairs.txt").string();
  MESHAE_RETURN_IF_ERROR(BuildCategories(dataset));
  if (AllNumbered(dataset)) {
    auto number = [&](int s) { return *dataset.shapes[s].number; };
    dataset.splits.push_back(RuleSplit(dataset, "unknown-individuals",
                                       [&](int s) { return IsTrainUnknownIndividuals(number(s)); }));
    dataset.splits.push_back(
        RuleSplit(dataset, "unknown-poses", [&](int s) { return IsTrainUnknownPoses(number(s)); }));
  }
  dataset.splits.push_back(AllSplit(dataset));
  return dataset;
}

absl::StatusOr<Dataset> LoadGallopStyle(const fs::path& root, const std::vector<fs::path>& subdirs,
                                        const DatasetLoadOptions& options) {
  Dataset dataset;
  dataset.root = root.string();
  dataset.layout = DatasetLayout::kGallop;
  dataset.ground_truth = GroundTruthKind::kIdentity;
  for (const fs::path& dir : subdirs) {
    MESHAE_ASSIGN_OR_RETURN(const std::vector<fs::path> files, ListMeshFiles(dir, options));
    const std::string category = dir.filename().string();
    MESHAE_RETURN_IF_ERROR(AddShapes(files, category, category + "_", dataset));
    if (static_cast<int64_t>(dataset.shapes.size()) > options.max_shapes) {
      return absl::ResourceExhaustedError(absl::StrCat(root.string(), " holds more than ", options.max_shapes,
                                                       " mesh files"));
    }
  }
  MESHAE_RETURN_IF_ERROR(BuildCategories(dataset));
  if (AllNumbered(dataset)) {
    dataset.splits.push_back(
        RuleSplit(dataset, "frames", [&](int s) { return IsTrainFrame(*dataset.shapes[s].number); }));
  }
  dataset.splits.push_back(AllSplit(dataset));
  return dataset;
}

// "camel-gallop-01" -> "camel": the name up to the first separator or digit.
std::string FlatCategory(const std::string& stem) {
  size_t end = 0;
  while (end < stem.size() && stem[end] != '-' && stem[end] != '_' &&
         !std::isdigit(static_cast<unsigned char>(stem[end]))) {
    ++end;
  }
  return end == 0 ? std::string("shapes") : stem.substr(0, end);
}

absl::StatusOr<Dataset> LoadFlat(const fs::path& root, const std::vector<fs::path>& files) {
  Dataset dataset;
  dataset.root = root.string();
  dataset.layout = DatasetLayout::kFlat;
  for (const fs::path& file : files) {
    MESHAE_RETURN_IF_ERROR(AddShapes({file}, FlatCategory(file.stem().string()), "", dataset));
  }
  // No number rule for the template here: the first by name is as good as any without ground truth.
  std::map<std::string, std::string> templates;
  for (const DatasetShape& shape : dataset.shapes) templates.emplace(shape.category, shape.name);
  MESHAE_RETURN_IF_ERROR(BuildCategories(dataset, templates));
  dataset.splits.push_back(AllSplit(dataset));
  return dataset;
}

absl::StatusOr<Dataset> LoadSynthetic(const fs::path& root, const DatasetLoadOptions& options) {
  const std::string path = (root / dataset_internal::kSyntheticManifestFileName).string();
  MESHAE_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path, options.max_manifest_bytes));
  const nlohmann::json manifest = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (manifest.is_discarded() || !manifest.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a JSON object"));
  }
  Dataset dataset;
  dataset.root = root.string();
  dataset.layout = DatasetLayout::kSynthetic;
  std::map<std::string, std::string> templates;
  bool all_canonical = true, all_vts = true;
  try {
    for (const nlohmann::json& category : manifest.at("categories")) {
      templates[category.at("name").get<std::string>()] = category.at("template").get<std::string>();
    }
    const nlohmann::json& shapes = manifest.at("shapes");
    if (static_cast<int64_t>(shapes.size()) > options.max_shapes) {
      return absl::ResourceExhaustedError(absl::StrCat(path, " lists more than ", options.max_shapes, " shapes"));
    }
    std::set<std::string> seen;
    for (const nlohmann::json& entry : shapes) {
      DatasetShape shape;
      shape.name = entry.at("name").get<std::string>();
      if (!seen.insert(shape.name).second) {
        return absl::InvalidArgumentError(absl::StrCat(path, ": shape '", shape.name, "' is listed twice"));
      }
      shape.category = entry.at("category").get<std::string>();
      shape.mesh_path = (root / entry.at("mesh").get<std::string>()).string();
      if (entry.contains("correspondences")) {
        shape.vts_path = (root / entry["correspondences"].get<std::string>()).string();
      } else {
        all_vts = false;
      }
      if (entry.contains("canonical")) {
        shape.canonical_path = (root / entry["canonical"].get<std::string>()).string();
      } else {
        all_canonical = false;
      }
      shape.number = TrailingNumber(shape.name);
      dataset.shapes.push_back(std::move(shape));
    }
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": unexpected content: ", e.what()));
  }
  if (dataset.shapes.empty()) return absl::InvalidArgumentError(absl::StrCat(path, " lists no shapes"));
  dataset.ground_truth = all_canonical ? GroundTruthKind::kCanonical
                         : all_vts     ? GroundTruthKind::kVtsRows
                                       : GroundTruthKind::kNone;
  MESHAE_RETURN_IF_ERROR(BuildCategories(dataset, templates));
  // Per category: the template and the first 75% (rounded up) in manifest order train, so every category has
  // shapes on both sides once it has at least two.
  std::set<int> train;
  for (const DatasetCategory& category : dataset.categories) {
    const size_t n = category.shapes.size();
    size_t n_train = std::min(n, std::max<size_t>(1, (3 * n + 3) / 4));
    if (n >= 2 && n_train == n) n_train = n - 1;
    std::vector<int> ordered{category.template_shape};
    for (int s : category.shapes) {
      if (s != category.template_shape) ordered.push_back(s);
    }
    for (size_t i = 0; i < n_train; ++i) train.insert(ordered[i]);
  }
  dataset.splits.push_back(RuleSplit(dataset, "default", [&](int s) { return train.count(s) > 0; }));
  dataset.splits.push_back(AllSplit(dataset));
  return dataset;
}

}  // namespace

namespace dataset_internal {

absl::StatusOr<Dataset> DetectLayout(const std::string& root_string, std::optional<DatasetLayout> forced,
                                     const DatasetLoadOptions& options) {
  const fs::path root(root_string);
  auto wants = [&](DatasetLayout layout) { return !forced || *forced == layout; };
  if (wants(DatasetLayout::kSynthetic) && (forced || fs::is_regular_file(root / kSyntheticManifestFileName))) {
    return LoadSynthetic(root, options);
  }
  if (wants(DatasetLayout::kFaustR) && (forced || fs::is_directory(root / "shapes"))) {
    if (!fs::is_directory(root / "shapes")) {
      return absl::NotFoundError(absl::StrCat("faust_r layout: no directory ", (root / "shapes").string()));
    }
    return LoadFaustStyle(root, options);
  }
  if (wants(DatasetLayout::kGallop)) {
    MESHAE_ASSIGN_OR_RETURN(const std::vector<fs::path> dirs, ListSubdirectories(root));
    std::vector<fs::path> with_meshes;
    for (const fs::path& dir : dirs) {
      MESHAE_ASSIGN_OR_RETURN(const std::vector<fs::path> files, ListMeshFiles(dir, options));
      if (!files.empty()) with_meshes.push_back(dir);
    }
    if (!with_meshes.empty() || forced) {
      if (with_meshes.empty()) {
        return absl::InvalidArgumentError(absl::StrCat("gallop layout: no subfolder of ", root.string(),
                                                       " holds mesh files"));
      }
      return LoadGallopStyle(root, with_meshes, options);
    }
  }
  if (wants(DatasetLayout::kFlat)) {
    MESHAE_ASSIGN_OR_RETURN(const std::vector<fs::path> files, ListMeshFiles(root, options));
    if (!files.empty()) return LoadFlat(root, files);
    if (forced) return absl::InvalidArgumentError(absl::StrCat("flat layout: no mesh files in ", root.string()));
  }
  return absl::InvalidArgumentError(absl::StrCat(
      "no dataset layout recognised in ", root.string(), ": expected ", kManifestFileName, ", ",
      kSyntheticManifestFileName, ", shapes/*.off (faust_r), one subfolder of meshes per category (gallop), or "
      "mesh files (flat)"));
}

}  // namespace dataset_internal

absl::StatusOr<Dataset> LoadDataset(const std::string& path, const DatasetLoadOptions& options) {
  std::error_code error;
  if (!fs::exists(path, error)) return absl::NotFoundError(absl::StrCat("dataset directory ", path, " does not exist"));
  if (!fs::is_directory(path, error)) {
    return absl::InvalidArgumentError(absl::StrCat("dataset path ", path, " is not a directory"));
  }
  const std::string manifest_path = (fs::path(path) / dataset_internal::kManifestFileName).string();
  Dataset dataset;
  if (fs::exists(manifest_path, error)) {
    MESHAE_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(manifest_path, options.max_manifest_bytes));
    MESHAE_ASSIGN_OR_RETURN(const std::optional<DatasetLayout> layout,
                            dataset_internal::ManifestLayout(text, manifest_path));
    if (layout == DatasetLayout::kManifest) {
      dataset.layout = DatasetLayout::kManifest;
    } else {
      MESHAE_ASSIGN_OR_RETURN(dataset, dataset_internal::DetectLayout(path, layout, options));
    }
    dataset.root = path;
    MESHAE_RETURN_IF_ERROR(dataset_internal::ApplyManifest(text, manifest_path, dataset));
  } else {
    MESHAE_ASSIGN_OR_RETURN(dataset, dataset_internal::DetectLayout(path, std::nullopt, options));
  }
  dataset.root = path;
  return dataset;
}

absl::StatusOr<std::vector<ShapePair>> LoadTestPairs(const Dataset& dataset, const TestPairsOptions& options) {
  if (dataset.test_pairs_path.empty()) {
    return absl::NotFoundError(absl::StrCat("dataset ", dataset.root, " has no test pairs file"));
  }
  const std::string& path = dataset.test_pairs_path;
  MESHAE_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path, options.max_file_bytes));
  std::set<std::string> names;
  for (const DatasetShape& shape : dataset.shapes) names.insert(shape.name);
  std::vector<ShapePair> pairs;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    line = absl::StripAsciiWhitespace(line);
    if (line.empty() || absl::StartsWith(line, "#")) continue;
    const std::vector<std::string> fields = absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    if (fields.size() != 2) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ":", line_number, ": expected 'source target', got '", line, "'"));
    }
    for (const std::string& name : fields) {
      if (!names.count(name)) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ":", line_number, ": '", name, "' is not a shape of dataset ", dataset.root));
      }
    }
    pairs.push_back(ShapePair{fields[0], fields[1]});
  }
  return pairs;
}

}  // namespace meshae
