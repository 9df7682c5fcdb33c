// meshae_dataset.json: the format is documented in core/data/dataset.h. Every key is checked for its type, and
// unknown keys are refused, because a user describing their own data learns of a typo only from an error.
#include <algorithm>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/common/status_macros.h"
#include "core/data/dataset_internal.h"

namespace meshae::dataset_internal {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kFormatVersion = 1;

absl::StatusOr<json> Parse(const std::string& text, const std::string& path) {
  json manifest = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (manifest.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(path, ": not valid JSON"));
  if (!manifest.is_object()) return absl::InvalidArgumentError(absl::StrCat(path, ": expected a JSON object"));
  if (manifest.value("format", "") != "meshae-dataset") {
    return absl::InvalidArgumentError(absl::StrCat(path, ": \"format\" must be \"meshae-dataset\""));
  }
  if (!manifest.contains("format_version") || !manifest["format_version"].is_number_integer() ||
      manifest["format_version"].get<int>() != kFormatVersion) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": \"format_version\" must be ", kFormatVersion));
  }
  static const std::set<std::string> kKeys = {"format", "format_version", "layout", "shapes",
                                              "categories", "ground_truth", "vts_index_base", "splits",
                                              "default_split", "test_pairs"};
  for (const auto& item : manifest.items()) {
    if (!kKeys.count(item.key())) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": unknown key \"", item.key(), "\" (known: ",
                                                     absl::StrJoin(kKeys, ", "), ")"));
    }
  }
  return manifest;
}

absl::StatusOr<std::string> StringAt(const json& object, const char* key, const std::string& where) {
  if (!object.is_object() || !object.contains(key) || !object[key].is_string()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": expected a string \"", key, "\""));
  }
  return object[key].get<std::string>();
}

absl::Status ReplaceShapes(const json& shapes, const std::string& path, Dataset& dataset) {
  if (!shapes.is_array() || shapes.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": \"shapes\" must be a non-empty array"));
  }
  dataset.shapes.clear();
  dataset.splits.clear();
  std::set<std::string> seen;
  for (size_t i = 0; i < shapes.size(); ++i) {
    const std::string where = absl::StrCat(path, ": shapes[", i, "]");
    const json& entry = shapes[i];
    DatasetShape shape;
    MESHAE_ASSIGN_OR_RETURN(shape.name, StringAt(entry, "name", where));
    MESHAE_ASSIGN_OR_RETURN(const std::string mesh, StringAt(entry, "mesh", where));
    MESHAE_ASSIGN_OR_RETURN(shape.category, StringAt(entry, "category", where));
    for (const auto& item : entry.items()) {
      if (item.key() != "name" && item.key() != "mesh" && item.key() != "category" &&
          item.key() != "correspondences") {
        return absl::InvalidArgumentError(absl::StrCat(where, ": unknown key \"", item.key(), "\""));
      }
    }
    if (!seen.insert(shape.name).second) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": shape name '", shape.name, "' is used twice"));
    }
    shape.mesh_path = (fs::path(dataset.root) / mesh).string();
    if (entry.contains("correspondences")) {
      MESHAE_ASSIGN_OR_RETURN(const std::string vts, StringAt(entry, "correspondences", where));
      shape.vts_path = (fs::path(dataset.root) / vts).string();
    }
    shape.number = TrailingNumber(fs::path(mesh).stem().string());
    dataset.shapes.push_back(std::move(shape));
  }
  bool any_vts = false, all_vts = true;
  for (const DatasetShape& shape : dataset.shapes) {
    any_vts = any_vts || !shape.vts_path.empty();
    all_vts = all_vts && !shape.vts_path.empty();
  }
  if (any_vts && !all_vts) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": \"correspondences\" must be given for every shape or for none"));
  }
  dataset.ground_truth = all_vts ? GroundTruthKind::kVtsRows : GroundTruthKind::kNone;
  return absl::OkStatus();
}

absl::StatusOr<std::vector<int>> ShapeList(const json& names, const std::string& where, const Dataset& dataset) {
  if (!names.is_array()) return absl::InvalidArgumentError(absl::StrCat(where, ": expected an array of names"));
  std::vector<int> indices;
  for (const json& name : names) {
    if (!name.is_string()) return absl::InvalidArgumentError(absl::StrCat(where, ": expected shape names"));
    absl::StatusOr<int> index = dataset.ShapeIndex(name.get<std::string>());
    if (!index.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": unknown shape '", name.get<std::string>(), "'"));
    }
    indices.push_back(*index);
  }
  std::sort(indices.begin(), indices.end());
  if (std::adjacent_find(indices.begin(), indices.end()) != indices.end()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": a shape is listed twice"));
  }
  return indices;
}

absl::Status ApplySplits(const json& splits, const std::string& path, Dataset& dataset) {
  if (!splits.is_object()) return absl::InvalidArgumentError(absl::StrCat(path, ": \"splits\" must be an object"));
  for (const auto& item : splits.items()) {
    const std::string where = absl::StrCat(path, ": splits.", item.key());
    if (!item.value().is_object()) return absl::InvalidArgumentError(absl::StrCat(where, ": expected an object"));
    DatasetSplit split{item.key(), {}, {}};
    for (const auto& part : item.value().items()) {
      if (part.key() != "train" && part.key() != "test") {
        return absl::InvalidArgumentError(absl::StrCat(where, ": unknown key \"", part.key(), "\""));
      }
    }
    if (item.value().contains("train")) {
      MESHAE_ASSIGN_OR_RETURN(split.train, ShapeList(item.value()["train"], where + ".train", dataset));
    }
    if (item.value().contains("test")) {
      MESHAE_ASSIGN_OR_RETURN(split.test, ShapeList(item.value()["test"], where + ".test", dataset));
    }
    for (int s : split.train) {
      if (std::binary_search(split.test.begin(), split.test.end(), s)) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": shape '", dataset.shapes[s].name, "' is in both train and test"));
      }
    }
    bool replaced = false;
    for (DatasetSplit& existing : dataset.splits) {
      if (existing.name == split.name) {
        existing = split;
        replaced = true;
      }
    }
    if (!replaced) dataset.splits.push_back(std::move(split));
  }
  return absl::OkStatus();
}

absl::StatusOr<GroundTruthKind> GroundTruthFromName(const json& value, const std::string& path) {
  const std::string name = value.is_string() ? value.get<std::string>() : "";
  for (GroundTruthKind kind : {GroundTruthKind::kNone, GroundTruthKind::kVtsRows, GroundTruthKind::kIdentity,
                               GroundTruthKind::kCanonical}) {
    if (name == GroundTruthKindName(kind)) return kind;
  }
  return absl::InvalidArgumentError(
      absl::StrCat(path, ": \"ground_truth\" must be one of none, vts, identity, canonical"));
}

}  // namespace

absl::StatusOr<std::optional<DatasetLayout>> ManifestLayout(const std::string& text, const std::string& path) {
  MESHAE_ASSIGN_OR_RETURN(const json manifest, Parse(text, path));
  // A manifest that lists its shapes needs no detection (and the directory may match no layout at all).
  if (!manifest.contains("layout")) {
    return manifest.contains("shapes") ? std::optional<DatasetLayout>(DatasetLayout::kManifest)
                                       : std::optional<DatasetLayout>();
  }
  const std::string name = manifest["layout"].is_string() ? manifest["layout"].get<std::string>() : "";
  if (name == "none") return std::optional<DatasetLayout>(DatasetLayout::kManifest);
  for (DatasetLayout layout :
       {DatasetLayout::kSynthetic, DatasetLayout::kFaustR, DatasetLayout::kGallop, DatasetLayout::kFlat}) {
    if (name == DatasetLayoutName(layout)) return std::optional<DatasetLayout>(layout);
  }
  return absl::InvalidArgumentError(
      absl::StrCat(path, ": \"layout\" must be one of none, synthetic, faust_r, gallop, flat"));
}

absl::Status ApplyManifest(const std::string& text, const std::string& path, Dataset& dataset) {
  MESHAE_ASSIGN_OR_RETURN(const json manifest, Parse(text, path));
  if (manifest.contains("shapes")) {
    MESHAE_RETURN_IF_ERROR(ReplaceShapes(manifest["shapes"], path, dataset));
  } else if (dataset.layout == DatasetLayout::kManifest) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": \"layout\": \"none\" needs a \"shapes\" list"));
  }

  // Templates: the manifest's where given, the detected ones otherwise (kept by name across a rebuild).
  std::map<std::string, std::string> templates;
  if (!manifest.contains("shapes")) {
    for (const DatasetCategory& category : dataset.categories) {
      templates[category.name] = dataset.shapes[category.template_shape].name;
    }
  }
  if (manifest.contains("categories")) {
    const json& categories = manifest["categories"];
    if (!categories.is_array()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": \"categories\" must be an array"));
    }
    for (size_t i = 0; i < categories.size(); ++i) {
      const std::string where = absl::StrCat(path, ": categories[", i, "]");
      MESHAE_ASSIGN_OR_RETURN(const std::string name, StringAt(categories[i], "name", where));
      MESHAE_ASSIGN_OR_RETURN(templates[name], StringAt(categories[i], "template", where));
    }
  }
  MESHAE_RETURN_IF_ERROR(BuildCategories(dataset, templates));

  if (manifest.contains("ground_truth")) {
    MESHAE_ASSIGN_OR_RETURN(dataset.ground_truth, GroundTruthFromName(manifest["ground_truth"], path));
    if (dataset.ground_truth == GroundTruthKind::kVtsRows) {
      for (const DatasetShape& shape : dataset.shapes) {
        if (shape.vts_path.empty()) {
          return absl::InvalidArgumentError(
              absl::StrCat(path, ": \"ground_truth\": \"vts\" but shape '", shape.name, "' has no .vts file"));
        }
      }
    }
    if (dataset.ground_truth == GroundTruthKind::kCanonical) {
      for (const DatasetShape& shape : dataset.shapes) {
        if (shape.canonical_path.empty()) {
          return absl::InvalidArgumentError(absl::StrCat(path, ": \"ground_truth\": \"canonical\" but shape '",
                                                         shape.name, "' has no canonical file"));
        }
      }
    }
  }
  if (manifest.contains("vts_index_base")) {
    const json& base = manifest["vts_index_base"];
    if (!base.is_number_integer() || (base.get<int>() != 0 && base.get<int>() != 1)) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": \"vts_index_base\" must be 0 or 1"));
    }
    dataset.vts_index_base = base.get<int>();
  }

  if (dataset.splits.empty() || dataset.splits.back().name != "all") {
    bool has_all = false;
    for (const DatasetSplit& split : dataset.splits) has_all = has_all || split.name == "all";
    if (!has_all) dataset.splits.push_back(AllSplit(dataset));
  }
  if (manifest.contains("splits")) MESHAE_RETURN_IF_ERROR(ApplySplits(manifest["splits"], path, dataset));
  if (manifest.contains("default_split")) {
    if (!manifest["default_split"].is_string()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": \"default_split\" must be a string"));
    }
    MESHAE_ASSIGN_OR_RETURN(const DatasetSplit* chosen, dataset.Split(manifest["default_split"].get<std::string>()));
    const std::string name = chosen->name;
    std::stable_partition(dataset.splits.begin(), dataset.splits.end(),
                          [&](const DatasetSplit& split) { return split.name == name; });
  }
  if (manifest.contains("test_pairs")) {
    if (!manifest["test_pairs"].is_string()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": \"test_pairs\" must be a string"));
    }
    dataset.test_pairs_path = (fs::path(dataset.root) / manifest["test_pairs"].get<std::string>()).string();
  }
  return absl::OkStatus();
}

}  // namespace meshae::dataset_internal
