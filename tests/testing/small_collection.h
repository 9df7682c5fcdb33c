// The smallest synthetic collection the service and server tests train on: three shapes per category of 300-360
// vertices (the template included), 100 landmarks. Trains a narrow network in seconds.
#pragma once

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/data/synthetic_collection.h"

namespace meshae::testing {

inline SyntheticCollectionOptions SmallCollectionOptions(std::vector<ShapeCategory> categories = AllShapeCategories()) {
  SyntheticCollectionOptions options;
  options.categories = std::move(categories);
  options.shapes_per_category = 3;
  options.min_vertices = 300;
  options.max_vertices = 360;
  options.num_landmarks = 100;
  return options;
}

// Writes that collection into `dir`.
inline absl::Status WriteSmallCollection(const std::string& dir,
                                         std::vector<ShapeCategory> categories = AllShapeCategories()) {
  absl::StatusOr<SyntheticCollection> collection = GenerateSyntheticCollection(SmallCollectionOptions(categories));
  if (!collection.ok()) return collection.status();
  return WriteSyntheticCollection(*collection, dir);
}

}  // namespace meshae::testing
