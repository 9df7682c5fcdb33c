// CODE.json (de)serialisation of latent codes (client/meshae_client.h).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "client/meshae_client.h"
#include "core/common/file_util.h"
#include "core/common/status_macros.h"

namespace meshae::client {
namespace {

using json = nlohmann::json;

constexpr int64_t kMaxCodeFileBytes = int64_t{256} << 20;

absl::Status FieldError(const std::string& key, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat("CODE.json: \"", key, "\" ", what));
}

}  // namespace

absl::Status ValidateLatentCode(const LatentCodeData& code) {
  if (code.model.empty()) return absl::InvalidArgumentError("latent code: empty model name");
  if (code.rows <= 0 || code.cols <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("latent code: rows and cols must be positive (rows ", code.rows, ", cols ", code.cols, ")"));
  }
  if (static_cast<int64_t>(code.rows) * code.cols != static_cast<int64_t>(code.values.size())) {
    return absl::InvalidArgumentError(absl::StrCat("latent code: rows * cols = ", int64_t{code.rows} * code.cols,
                                                   " but there are ", code.values.size(), " values"));
  }
  for (size_t i = 0; i < code.values.size(); ++i) {
    if (!std::isfinite(code.values[i])) {
      return absl::InvalidArgumentError(absl::StrCat("latent code: value ", i, " is not finite"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::string> CodeFileToJson(const CodeFile& file) {
  MESHAE_RETURN_IF_ERROR(ValidateLatentCode(file.code));
  // One key per line, values compact; floats in the shortest text that reads back to the same float.
  std::string out = "{\n";
  absl::StrAppend(&out, "  \"format\": \"meshae-code\",\n  \"format_version\": 1,\n");
  absl::StrAppend(&out, "  \"model\": ", json(file.code.model).dump(), ",\n");
  absl::StrAppend(&out, "  \"model_version\": ", file.code.model_version, ",\n");
  absl::StrAppend(&out, "  \"rows\": ", file.code.rows, ",\n  \"cols\": ", file.code.cols, ",\n");
  if (!file.template_category.empty()) {
    absl::StrAppend(&out, "  \"template_category\": ", json(file.template_category).dump(), ",\n");
  }
  if (file.normalization) {
    const Normalization& n = *file.normalization;
    if (!std::isfinite(n.center[0]) || !std::isfinite(n.center[1]) || !std::isfinite(n.center[2]) ||
        !std::isfinite(n.scale)) {
      return absl::InvalidArgumentError("latent code: normalization is not finite");
    }
    json norm = {{"center", {n.center[0], n.center[1], n.center[2]}}, {"scale", n.scale}};
    absl::StrAppend(&out, "  \"normalization\": ", norm.dump(), ",\n");
  }
  out += "  \"values\": [";
  char buffer[32];
  for (size_t i = 0; i < file.code.values.size(); ++i) {
    const float v = file.code.values[i];
    for (int precision = 6; precision <= 9; ++precision) {  // 9 significant digits always round-trip a float
      std::snprintf(buffer, sizeof(buffer), "%.*g", precision, static_cast<double>(v));
      if (std::strtof(buffer, nullptr) == v) break;
    }
    absl::StrAppend(&out, i ? ", " : "", buffer);
  }
  out += "]\n}\n";
  return out;
}

absl::StatusOr<CodeFile> CodeFileFromJson(const std::string& text) {
  json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError("CODE.json: not valid JSON");
  if (!j.is_object()) return absl::InvalidArgumentError("CODE.json: not a JSON object");
  static const char* const kKeys[] = {"format", "format_version", "model", "model_version", "rows",
                                      "cols", "values", "template_category", "normalization"};
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool known = false;
    for (const char* k : kKeys) known = known || it.key() == k;
    if (!known) return FieldError(it.key(), "is not a CODE.json key");
  }
  auto require = [&](const char* key) -> absl::StatusOr<const json*> {
    auto it = j.find(key);
    if (it == j.end()) return FieldError(key, "is missing");
    return &*it;
  };
  MESHAE_ASSIGN_OR_RETURN(const json* format, require("format"));
  if (!format->is_string() || format->get<std::string>() != "meshae-code") {
    return FieldError("format", "must be \"meshae-code\"");
  }
  MESHAE_ASSIGN_OR_RETURN(const json* version, require("format_version"));
  if (!version->is_number_integer() || version->get<int64_t>() != 1) {
    return FieldError("format_version", "must be 1");
  }
  CodeFile file;
  MESHAE_ASSIGN_OR_RETURN(const json* model, require("model"));
  if (!model->is_string() || model->get<std::string>().empty()) return FieldError("model", "must be a non-empty string");
  file.code.model = model->get<std::string>();
  MESHAE_ASSIGN_OR_RETURN(const json* model_version, require("model_version"));
  if (!model_version->is_number_integer() || model_version->get<int64_t>() < 0) {
    return FieldError("model_version", "must be a non-negative integer");
  }
  file.code.model_version = model_version->get<int64_t>();
  for (const char* key : {"rows", "cols"}) {
    MESHAE_ASSIGN_OR_RETURN(const json* v, require(key));
    if (!v->is_number_integer() || v->get<int64_t>() <= 0 || v->get<int64_t>() > (int64_t{1} << 24)) {
      return FieldError(key, "must be a positive integer");
    }
    (std::string(key) == "rows" ? file.code.rows : file.code.cols) = static_cast<int>(v->get<int64_t>());
  }
  MESHAE_ASSIGN_OR_RETURN(const json* values, require("values"));
  if (!values->is_array()) return FieldError("values", "must be an array of numbers");
  file.code.values.reserve(values->size());
  for (size_t i = 0; i < values->size(); ++i) {
    const json& v = (*values)[i];
    // JSON has no NaN or infinity literal; null is what some writers emit for them.
    if (!v.is_number()) return FieldError("values", absl::StrCat("entry ", i, " is not a finite number"));
    const double d = v.get<double>();
    if (!std::isfinite(d) || std::fabs(d) > 3.4028234663852886e38) {
      return FieldError("values", absl::StrCat("entry ", i, " is not a finite float"));
    }
    file.code.values.push_back(static_cast<float>(d));
  }
  if (static_cast<int64_t>(file.code.rows) * file.code.cols != static_cast<int64_t>(file.code.values.size())) {
    return FieldError("values", absl::StrCat("has ", file.code.values.size(), " entries, rows * cols = ",
                                             int64_t{file.code.rows} * file.code.cols));
  }
  if (auto it = j.find("template_category"); it != j.end()) {
    if (!it->is_string()) return FieldError("template_category", "must be a string");
    file.template_category = it->get<std::string>();
  }
  if (auto it = j.find("normalization"); it != j.end()) {
    if (!it->is_object()) return FieldError("normalization", "must be an object {center: [x, y, z], scale}");
    Normalization n;
    auto center = it->find("center");
    auto scale = it->find("scale");
    if (center == it->end() || !center->is_array() || center->size() != 3) {
      return FieldError("normalization", "needs \"center\": [x, y, z]");
    }
    for (int k = 0; k < 3; ++k) {
      if (!(*center)[k].is_number() || !std::isfinite((*center)[k].get<double>())) {
        return FieldError("normalization", "center must hold finite numbers");
      }
      n.center[k] = (*center)[k].get<double>();
    }
    if (scale == it->end() || !scale->is_number() || !std::isfinite(scale->get<double>()) ||
        scale->get<double>() <= 0) {
      return FieldError("normalization", "needs a finite positive \"scale\"");
    }
    n.scale = scale->get<double>();
    for (auto k = it->begin(); k != it->end(); ++k) {
      if (k.key() != "center" && k.key() != "scale") return FieldError("normalization." + k.key(), "is not a key");
    }
    file.normalization = n;
  }
  return file;
}

absl::StatusOr<CodeFile> ReadCodeFile(const std::string& path) {
  MESHAE_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path, kMaxCodeFileBytes));
  absl::StatusOr<CodeFile> file = CodeFileFromJson(text);
  if (!file.ok()) return Annotate(file.status(), path);
  return file;
}

absl::Status WriteCodeFile(const std::string& path, const CodeFile& file) {
  MESHAE_ASSIGN_OR_RETURN(std::string text, CodeFileToJson(file));
  return Annotate(WriteFileAtomically(path, text), path);
}

}  // namespace meshae::client
