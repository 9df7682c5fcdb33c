// Pieces of LoadDataset shared between dataset.cc (layout detection, splits) and dataset_manifest.cc (the
// meshae_dataset.json format). Not part of the public API.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/data/dataset.h"

namespace meshae::dataset_internal {

inline constexpr char kManifestFileName[] = "meshae_dataset.json";
inline constexpr char kSyntheticManifestFileName[] = "collection.json";

// The dataset of the layout found in `root` (or of `forced` when set), without a meshae_dataset.json.
absl::StatusOr<Dataset> DetectLayout(const std::string& root, std::optional<DatasetLayout> forced,
                                     const DatasetLoadOptions& options);

// Rebuilds Dataset::categories from the shapes' category names, in order of first appearance. A category's
// template is `templates[name]` when given (InvalidArgument if that shape is not in the category), else its
// lowest-numbered shape, else its first.
absl::Status BuildCategories(Dataset& dataset, const std::map<std::string, std::string>& templates = {});

// A split whose train part is the shapes for which `is_train` holds and whose test part is the others.
DatasetSplit RuleSplit(const Dataset& dataset, const std::string& name, const std::function<bool(int)>& is_train);

// The split "all": every shape train.
DatasetSplit AllSplit(const Dataset& dataset);

// Interprets the manifest text (path for messages) on top of `dataset` (the detected layout, or an empty dataset
// with layout kManifest for "layout": "none").
absl::Status ApplyManifest(const std::string& manifest_text, const std::string& manifest_path, Dataset& dataset);

// The manifest's "layout" value: nullopt for absent (detect), kManifest for "none". InvalidArgument for a
// malformed file or an unknown layout name.
absl::StatusOr<std::optional<DatasetLayout>> ManifestLayout(const std::string& manifest_text,
                                                            const std::string& manifest_path);

}  // namespace meshae::dataset_internal
