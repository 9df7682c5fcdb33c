// Where a Train request's data comes from: a dataset directory NAME under the server's data root (never a path
// that leaves it), or shapes uploaded with the request, written as a manifest-layout dataset
// (core/data/dataset.h) into a fresh directory that the job removes when it ends.
#pragma once

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "meshae/v1/meshae.pb.h"
#include "server/proto_convert.h"

namespace meshae::server {

// InvalidArgument unless `name` is one path component of [A-Za-z0-9_.-] (1-128 characters) not starting with '.'.
absl::Status CheckDatasetName(const std::string& name, const std::string& what = "dataset name");

// The canonical directory of dataset `name` under `data_root`. FailedPrecondition when no data root is
// configured; InvalidArgument for a bad name; NotFound when it is not an existing directory inside the root.
absl::StatusOr<std::string> ResolveServerDataset(const std::string& data_root, const std::string& name);

struct UploadedData {
  std::string directory;     // the written dataset (remove when done)
  bool has_ground_truth = false;
};

// Decodes every uploaded shape (with the server's caps), checks names, categories, correspondence rows and test
// shapes, and writes the dataset into a new directory under `parent` (created when missing). Nothing is left
// behind on error.
absl::StatusOr<UploadedData> WriteUploadedDataset(const meshae::v1::UploadedDataset& data, const std::string& parent,
                                                  const ConvertOptions& options);

}  // namespace meshae::server
