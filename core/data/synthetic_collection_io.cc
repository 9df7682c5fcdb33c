// Files of a synthetic collection: the layout documented in core/data/synthetic_collection.h.
#include <charconv>
#include <filesystem>
#include <string>
#include <system_error>

#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "core/common/file_util.h"
#include "core/common/status_macros.h"
#include "core/data/synthetic_collection.h"
#include "core/mesh/mesh_io.h"

namespace meshae {
namespace {

constexpr int kManifestFormatVersion = 1;

// Shortest decimal that reads back to the same double: exact, compact, and the same bytes on every run.
void AppendNumber(std::string& out, double x) {
  char buf[32];
  const auto result = std::to_chars(buf, buf + sizeof buf, x);
  out.append(buf, result.ptr);
}

// "ux uy uz rx ry rz" per row.
std::string CanonicalText(const VertexMatrix& sphere, const VertexMatrix& rest) {
  std::string out;
  out.reserve(static_cast<size_t>(sphere.rows()) * 120);
  for (int64_t v = 0; v < sphere.rows(); ++v) {
    for (int d = 0; d < 3; ++d) {
      AppendNumber(out, sphere(v, d));
      out.push_back(' ');
    }
    for (int d = 0; d < 3; ++d) {
      AppendNumber(out, rest(v, d));
      out.push_back(d < 2 ? ' ' : '\n');
    }
  }
  return out;
}

// FAUST_r convention: one-based vertex ids, one per line.
std::string VtsText(const std::vector<int>& landmark_to_vertex) {
  std::string out;
  out.reserve(landmark_to_vertex.size() * 6);
  for (int v : landmark_to_vertex) absl::StrAppend(&out, v + 1, "\n");
  return out;
}

std::string MeshPath(const std::string& name) { return absl::StrCat("shapes/", name, ".off"); }
std::string VtsPath(const std::string& name) { return absl::StrCat("corres/", name, ".vts"); }
std::string CanonicalPath(const std::string& name) { return absl::StrCat("canonical/", name, ".txt"); }
std::string LandmarksPath(ShapeCategory category) {
  return absl::StrCat("canonical/", ShapeCategoryName(category), "_landmarks.txt");
}

nlohmann::ordered_json QualityJson(const TriangleQuality& q) {
  return {{"min_angle_deg", q.min_angle_deg},
          {"mean_min_angle_deg", q.mean_min_angle_deg},
          {"max_angle_deg", q.max_angle_deg},
          {"fraction_below_20deg", q.fraction_below_20deg},
          {"fraction_below_10deg", q.fraction_below_10deg}};
}

std::string ManifestText(const SyntheticCollection& collection) {
  const SyntheticCollectionOptions& o = collection.options;
  nlohmann::ordered_json manifest;
  manifest["format"] = "meshae-synthetic-collection";
  manifest["format_version"] = kManifestFormatVersion;
  manifest["generator"] = {{"seed", o.seed},
                           {"shapes_per_category", o.shapes_per_category},
                           {"min_vertices", o.min_vertices},
                           {"max_vertices", o.max_vertices},
                           {"template_vertices", o.template_vertices},
                           {"num_landmarks", o.num_landmarks},
                           {"relaxation_iterations", o.tessellation.relaxation_iterations},
                           {"density_subdivisions", o.tessellation.density_subdivisions}};
  manifest["layout"] = {{"mesh", "shapes/<name>.off"},
                        {"correspondences", "corres/<name>.vts"},
                        {"correspondence_index_base", 1},
                        {"canonical", "canonical/<name>.txt"},
                        {"landmarks", "canonical/<category>_landmarks.txt"},
                        {"canonical_columns", {"ux", "uy", "uz", "rx", "ry", "rz"}}};
  nlohmann::ordered_json categories = nlohmann::ordered_json::array();
  for (const SyntheticCategory& category : collection.categories) {
    categories.push_back({{"name", ShapeCategoryName(category.category)},
                          {"template", collection.shapes[category.template_index].name},
                          {"num_shapes", o.shapes_per_category},
                          {"num_landmarks", category.landmarks.sphere.rows()},
                          {"landmarks", LandmarksPath(category.category)},
                          {"pose_parameters", PoseParameterNames(category.category)}});
  }
  manifest["categories"] = std::move(categories);
  nlohmann::ordered_json shapes = nlohmann::ordered_json::array();
  for (const SyntheticShape& shape : collection.shapes) {
    nlohmann::ordered_json pose = nlohmann::ordered_json::object();
    const std::vector<std::string>& names = PoseParameterNames(shape.category());
    for (size_t i = 0; i < names.size(); ++i) pose[names[i]] = shape.pose.parameters[i];
    shapes.push_back({{"name", shape.name},
                      {"category", ShapeCategoryName(shape.category())},
                      {"template", shape.is_template},
                      {"num_vertices", shape.mesh.num_vertices()},
                      {"num_faces", shape.mesh.num_faces()},
                      {"tessellation_seed", shape.tessellation_seed},
                      {"mesh", MeshPath(shape.name)},
                      {"correspondences", VtsPath(shape.name)},
                      {"canonical", CanonicalPath(shape.name)},
                      {"pose", std::move(pose)},
                      {"quality", QualityJson(shape.quality)}});
  }
  manifest["shapes"] = std::move(shapes);
  return manifest.dump(2) + "\n";
}

absl::Status MakeDirectory(const std::filesystem::path& dir) {
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  if (error) {
    return absl::PermissionDeniedError(absl::StrCat("cannot create directory ", dir.string(), ": ", error.message()));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status WriteSyntheticCollection(const SyntheticCollection& collection, const std::string& output_dir) {
  for (const SyntheticShape& shape : collection.shapes) {
    if (shape.name.empty()) {
      return absl::InvalidArgumentError("a shape of the collection has no name (made outside a collection?)");
    }
  }
  const std::filesystem::path root(output_dir);
  for (const char* sub : {"shapes", "corres", "canonical"}) MESHAE_RETURN_IF_ERROR(MakeDirectory(root / sub));
  auto at = [&](const std::string& relative) { return (root / relative).string(); };

  for (const SyntheticCategory& category : collection.categories) {
    MESHAE_RETURN_IF_ERROR(WriteFileAtomically(at(LandmarksPath(category.category)),
                                               CanonicalText(category.landmarks.sphere, category.landmarks.rest)));
  }
  for (const SyntheticShape& shape : collection.shapes) {
    MESHAE_RETURN_IF_ERROR(WriteMesh(at(MeshPath(shape.name)), shape.mesh));
    MESHAE_RETURN_IF_ERROR(WriteFileAtomically(at(VtsPath(shape.name)), VtsText(shape.landmark_to_vertex)));
    MESHAE_RETURN_IF_ERROR(
        WriteFileAtomically(at(CanonicalPath(shape.name)), CanonicalText(shape.canonical, shape.canonical_rest)));
  }
  // The manifest last: a directory with a manifest has all the files it lists.
  return WriteFileAtomically(at("collection.json"), ManifestText(collection));
}

absl::StatusOr<std::vector<int>> ReadVtsFile(const std::string& path) {
  MESHAE_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  std::vector<int> ids;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    line = absl::StripAsciiWhitespace(line);
    if (line.empty()) continue;
    int id = 0;
    if (!absl::SimpleAtoi(line, &id) || id < 1) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ":", line_number, ": expected a one-based vertex id, got '", line, "'"));
    }
    ids.push_back(id - 1);
  }
  return ids;
}

}  // namespace meshae
