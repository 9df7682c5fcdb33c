#include "server/training_data.h"

#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <system_error>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/mesh/mesh_io.h"

namespace meshae::server {

namespace fs = std::filesystem;
namespace pb = meshae::v1;

absl::Status CheckDatasetName(const std::string& name, const std::string& what) {
  if (name.empty()) return absl::InvalidArgumentError(absl::StrCat(what, " is empty"));
  if (name.size() > 128) return absl::InvalidArgumentError(absl::StrCat(what, " is longer than 128 characters"));
  if (name[0] == '.') return absl::InvalidArgumentError(absl::StrCat(what, " '", name, "' starts with '.'"));
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
                    c == '-' || c == '.';
    if (!ok) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, " '", name, "' has a character outside [A-Za-z0-9_.-]"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::string> ResolveServerDataset(const std::string& data_root, const std::string& name) {
  if (data_root.empty()) {
    return absl::FailedPreconditionError("this server has no --data-root: server datasets are not available");
  }
  MESHAE_RETURN_IF_ERROR(CheckDatasetName(name, "server_dataset"));
  std::error_code ec;
  const fs::path root = fs::weakly_canonical(fs::path(data_root), ec);
  if (ec) return absl::FailedPreconditionError(absl::StrCat("data root ", data_root, ": ", ec.message()));
  const fs::path dir = fs::weakly_canonical(root / name, ec);
  if (ec) return absl::NotFoundError(absl::StrCat("server dataset '", name, "': ", ec.message()));
  // The canonical path must stay inside the root (a symbolic link could point anywhere).
  const std::string root_s = root.string(), dir_s = dir.string();
  if (dir_s.size() <= root_s.size() || dir_s.compare(0, root_s.size(), root_s) != 0 ||
      (root_s.back() != '/' && dir_s[root_s.size()] != '/')) {
    return absl::InvalidArgumentError(absl::StrCat("server dataset '", name, "' leaves the data root"));
  }
  if (!fs::is_directory(dir, ec)) {
    return absl::NotFoundError(absl::StrCat("no server dataset '", name, "' under the data root"));
  }
  return dir_s;
}

namespace {

absl::Status WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  out.close();
  if (!out) return absl::InternalError(absl::StrCat("cannot write ", path.string()));
  return absl::OkStatus();
}

// Writes an uploaded dataset shape by shape, keeping what the manifest and the cross-shape checks need.
class UploadWriter {
 public:
  UploadWriter(fs::path dir, std::string ground_truth, const ConvertOptions& options)
      : dir_(std::move(dir)), gt_(std::move(ground_truth)), rows_(gt_ == "rows"), options_(options) {}

  absl::Status AddShape(int i, const pb::UploadedShape& shape) {
    const std::string what = absl::StrCat("uploaded shape ", i);
    MESHAE_RETURN_IF_ERROR(CheckDatasetName(shape.name(), absl::StrCat(what, ": name")));
    if (!names_.insert(shape.name()).second) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": duplicate name '", shape.name(), "'"));
    }
    const std::string category = shape.category().empty() ? "default" : shape.category();
    MESHAE_RETURN_IF_ERROR(CheckDatasetName(category, absl::StrCat(what, ": category")));
    MESHAE_ASSIGN_OR_RETURN(const IngestedMesh ingested,
                            MeshFromProto(shape.mesh(), options_, what + " '" + shape.name() + "'"));
    const TriMesh& mesh = ingested.mesh();
    if (shape.is_template()) {
      auto [it, inserted] = templates_.emplace(category, shape.name());
      if (!inserted && it->second != shape.name()) {
        return absl::InvalidArgumentError(absl::StrCat(what, ": category '", category, "' already has template '",
                                                       it->second, "'"));
      }
    }
    nlohmann::json entry = {{"name", shape.name()}, {"mesh", "shapes/" + shape.name() + ".ply"},
                            {"category", category}};
    if (rows_) {
      MESHAE_RETURN_IF_ERROR(WriteRows(what, category, shape, mesh.num_vertices()));
      entry["correspondences"] = "corres/" + shape.name() + ".vts";
    } else if (gt_ == "identity") {
      auto [it, inserted] = category_vertices_.emplace(category, mesh.num_vertices());
      if (!inserted && it->second != mesh.num_vertices()) {
        return absl::InvalidArgumentError(absl::StrCat(what, ": ground_truth 'identity' needs equal vertex counts "
                                                       "in category '", category, "' (", mesh.num_vertices(),
                                                       " vs ", it->second, ")"));
      }
    }
    MeshWriteOptions write;
    write.binary = true;
    MESHAE_RETURN_IF_ERROR(WriteMesh((dir_ / "shapes" / (shape.name() + ".ply")).string(), mesh, write));
    templates_.emplace(category, shape.name());  // default: the first shape of the category
    shapes_.push_back(std::move(entry));
    order_.push_back(shape.name());
    return absl::OkStatus();
  }

  // The manifest, once every shape is written: the test shapes held out of the one split "uploaded".
  absl::Status WriteManifest(const google::protobuf::RepeatedPtrField<std::string>& test_shapes) const {
    std::set<std::string> test;
    for (const std::string& t : test_shapes) {
      if (!names_.count(t)) return absl::InvalidArgumentError(absl::StrCat("test shape '", t, "' is not uploaded"));
      test.insert(t);
    }
    nlohmann::json train_list = nlohmann::json::array(), test_list = nlohmann::json::array();
    for (const std::string& n : order_) (test.count(n) ? test_list : train_list).push_back(n);
    if (train_list.empty()) return absl::InvalidArgumentError("every uploaded shape is a test shape");
    nlohmann::json categories = nlohmann::json::array();
    for (const auto& [category, shape] : templates_) categories.push_back({{"name", category}, {"template", shape}});
    nlohmann::json manifest = {{"format", "meshae-dataset"},
                               {"format_version", 1},
                               {"layout", "none"},
                               {"shapes", shapes_},
                               {"categories", categories},
                               {"splits", {{"uploaded", {{"train", train_list}, {"test", test_list}}}}},
                               {"default_split", "uploaded"}};
    if (rows_) {
      manifest["ground_truth"] = "vts";
      manifest["vts_index_base"] = 0;
    } else {
      manifest["ground_truth"] = gt_ == "identity" ? "identity" : "none";
    }
    return WriteText(dir_ / "meshae_dataset.json", manifest.dump(2));
  }

 private:
  // Ground truth "rows": the shape's correspondence rows, as many as its category's other shapes have.
  absl::Status WriteRows(const std::string& what, const std::string& category, const pb::UploadedShape& shape,
                         int64_t num_vertices) {
    if (shape.correspondence_rows_size() == 0) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": ground_truth 'rows' needs correspondence_rows"));
    }
    auto [it, inserted] = category_rows_.emplace(category, shape.correspondence_rows_size());
    if (!inserted && it->second != shape.correspondence_rows_size()) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": ", shape.correspondence_rows_size(),
                                                     " correspondence rows, other shapes of category '", category,
                                                     "' have ", it->second));
    }
    std::string vts;
    for (int k = 0; k < shape.correspondence_rows_size(); ++k) {
      const int v = shape.correspondence_rows(k);
      if (v < 0 || v >= num_vertices) {
        return absl::InvalidArgumentError(absl::StrCat(what, ": correspondence row ", k, " names vertex ", v,
                                                       " of ", num_vertices));
      }
      absl::StrAppend(&vts, v, "\n");
    }
    return WriteText(dir_ / "corres" / (shape.name() + ".vts"), vts);
  }

  const fs::path dir_;
  const std::string gt_;
  const bool rows_;
  const ConvertOptions& options_;
  std::set<std::string> names_;
  std::map<std::string, std::string> templates_;      // category -> template
  std::map<std::string, int> category_rows_;          // rows: correspondence count per category
  std::map<std::string, int64_t> category_vertices_;  // identity: vertex count per category
  std::vector<std::string> order_;
  nlohmann::json shapes_ = nlohmann::json::array();
};

absl::StatusOr<UploadedData> WriteInto(const pb::UploadedDataset& data, const fs::path& dir,
                                       const ConvertOptions& options) {
  const std::string& gt = data.ground_truth();
  if (gt != "" && gt != "none" && gt != "rows" && gt != "identity") {
    return absl::InvalidArgumentError(
        absl::StrCat("uploaded.ground_truth '", gt, "': expected none, rows or identity"));
  }
  if (data.shapes_size() == 0) return absl::InvalidArgumentError("uploaded dataset has no shapes");
  fs::create_directories(dir / "shapes");
  if (gt == "rows") fs::create_directories(dir / "corres");
  UploadWriter writer(dir, gt, options);
  for (int i = 0; i < data.shapes_size(); ++i) MESHAE_RETURN_IF_ERROR(writer.AddShape(i, data.shapes(i)));
  MESHAE_RETURN_IF_ERROR(writer.WriteManifest(data.test_shapes()));
  UploadedData out;
  out.directory = dir.string();
  out.has_ground_truth = gt == "rows" || gt == "identity";
  return out;
}

}  // namespace

absl::StatusOr<UploadedData> WriteUploadedDataset(const pb::UploadedDataset& data, const std::string& parent,
                                                  const ConvertOptions& options) {
  std::error_code ec;
  fs::create_directories(parent, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", parent, ": ", ec.message()));
  std::string templ = (fs::path(parent) / "upload-XXXXXX").string();
  if (mkdtemp(templ.data()) == nullptr) {
    return absl::InternalError(absl::StrCat("cannot create a directory under ", parent));
  }
  const fs::path dir(templ);
  absl::StatusOr<UploadedData> result;
  try {
    result = WriteInto(data, dir, options);
  } catch (const std::exception& e) {
    result = absl::InternalError(absl::StrCat("writing the uploaded dataset: ", e.what()));
  }
  if (!result.ok()) fs::remove_all(dir, ec);
  return result;
}

}  // namespace meshae::server
