#include "core/model/saved_basis.h"

#include <sys/stat.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <set>
#include <string_view>
#include <utility>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/common/binary_io.h"
#include "core/common/content_hash.h"
#include "core/common/quoted.h"
#include "core/common/file_util.h"
#include "core/common/status_macros.h"

namespace meshae {
namespace {

using Json = nlohmann::json;

constexpr char kFormat[] = "meshae-basis";
constexpr int kFormatVersion = 1;
constexpr char kManifestName[] = "manifest.json";
constexpr char kBasisName[] = "basis.bin";

// Each binary file opens with its own magic and version, so a file copied into the wrong slot is refused even
// when the manifest's checksum was recomputed for it.
constexpr char kBasisMagic[8] = {'M', 'S', 'H', 'A', 'E', 'B', 'A', 'S'};
constexpr char kTemplateMagic[8] = {'M', 'S', 'H', 'A', 'E', 'T', 'P', 'L'};
constexpr uint32_t kBinaryVersion = 1;
// Caps on what a corrupt header may ask for; far above any real basis (the design uses k1 = 48).
constexpr uint64_t kMaxK = 4096;
constexpr uint64_t kMaxNameBytes = 4096;

std::string TemplateFileName(size_t i) { return absl::StrCat("template-", i, ".bin"); }

std::string JoinPath(const std::string& dir, const std::string& name) {
  return (std::filesystem::path(dir) / name).string();
}

bool AllFinite(const Eigen::Ref<const Eigen::MatrixXd>& m) { return m.allFinite(); }

// ---------------------------------------------------------------------------------------------------------------
// Consistency.

absl::Status CheckConfig(const SavedBasisConfig& c) {
  if (c.k1 < 1 || static_cast<uint64_t>(c.k1) > kMaxK) {
    return absl::InvalidArgumentError(absl::StrFormat("config.k1 = %d is outside [1, %d]", c.k1, kMaxK));
  }
  if (c.k2 < 1 || c.k2 > c.k1) {
    return absl::InvalidArgumentError(absl::StrFormat("config.k2 = %d is outside [1, k1 = %d]", c.k2, c.k1));
  }
  if (c.maps != "gt" && c.maps != "axiomatic" && c.maps != "learned") {
    return absl::InvalidArgumentError(
        absl::StrCat("config.maps = \"", c.maps, "\", expected \"gt\", \"axiomatic\" or \"learned\""));
  }
  if (c.num_shapes < 0 || c.num_edges < 0) {
    return absl::InvalidArgumentError(
        absl::StrFormat("config.num_shapes = %d and config.num_edges = %d must not be negative", c.num_shapes,
                        c.num_edges));
  }
  // JSON has no NaN or infinity (nlohmann writes null), so these could not be read back.
  if (!std::isfinite(c.consistency_error) || !std::isfinite(c.clb_constraint_error)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "config.consistency_error = %g and config.clb_constraint_error = %g must be finite", c.consistency_error,
        c.clb_constraint_error));
  }
  return absl::OkStatus();
}

absl::Status CheckTemplate(const BasisTemplate& t, size_t i, const SavedBasisConfig& c) {
  const std::string where = absl::StrCat("templates[", i, "] (category \"", t.category, "\")");
  if (t.category.empty()) return absl::InvalidArgumentError(absl::StrCat(where, ": empty category"));
  if (t.Ytilde.rows() != c.k1 || t.Ytilde.cols() != c.k2) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: Ytilde is %d by %d, expected k1 by k2 = %d by %d", where,
                                                      t.Ytilde.rows(), t.Ytilde.cols(), c.k1, c.k2));
  }
  if (!AllFinite(t.Ytilde)) return absl::InvalidArgumentError(absl::StrCat(where, ": Ytilde has non-finite entries"));
  if (!t.normalization.center.allFinite() || !std::isfinite(t.normalization.scale) || t.normalization.scale <= 0) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": normalization is not a finite positive similarity"));
  }
  if (t.metric_box.min.hasNaN() || t.metric_box.max.hasNaN()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": metric_box has NaN"));
  }
  const int64_t nv = t.mesh.num_vertices();
  if (t.mesh.empty()) return absl::InvalidArgumentError(absl::StrCat(where, ": empty mesh"));
  if (!t.mesh.V.allFinite()) return absl::InvalidArgumentError(absl::StrCat(where, ": mesh has non-finite vertices"));
  // A hostile file could otherwise smuggle out-of-range face indices into later gathers.
  if (t.mesh.F.minCoeff() < 0 || t.mesh.F.maxCoeff() >= nv) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: face indices outside [0, %d)", where, nv));
  }
  const MeshOperators& ops = t.operators;
  if (ops.num_vertices() != nv || ops.evecs.rows() != nv || ops.L.rows() != nv || ops.L.cols() != nv) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: operators describe %d vertices (evecs %d rows, L %d by %d), the mesh has %d", where, ops.num_vertices(),
        ops.evecs.rows(), ops.L.rows(), ops.L.cols(), nv));
  }
  if (ops.k() < c.k1 || ops.evecs.cols() != ops.k()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: operators have %d eigenvalues and %d eigenvectors, need k1 = %d",
                                                      where, ops.k(), ops.evecs.cols(), c.k1));
  }
  if (!AllFinite(ops.evecs.leftCols(c.k1)) || !ops.evals.allFinite() || !ops.mass.allFinite()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": operators have non-finite eigenpairs or mass"));
  }
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------------------------------
// Binary files.

void PutHeader(ByteWriter& w, const char (&magic)[8]) {
  w.PutBytes(magic, sizeof(magic));
  w.Put<uint32_t>(kBinaryVersion);
}

absl::Status GetHeader(ByteReader& r, const char (&magic)[8]) {
  char found[8];
  MESHAE_RETURN_IF_ERROR(r.Get(found));
  if (std::memcmp(found, magic, sizeof(found)) != 0) return absl::DataLossError("bad magic");
  uint32_t version = 0;
  MESHAE_RETURN_IF_ERROR(r.Get(version));
  if (version != kBinaryVersion) {
    return absl::DataLossError(absl::StrFormat("binary version %d, this build reads %d", version, kBinaryVersion));
  }
  return absl::OkStatus();
}

void PutRow3(ByteWriter& w, const Eigen::RowVector3d& v) {
  for (int j = 0; j < 3; ++j) w.Put<double>(v[j]);
}

absl::Status GetRow3(ByteReader& r, Eigen::RowVector3d& v) {
  for (int j = 0; j < 3; ++j) MESHAE_RETURN_IF_ERROR(r.Get(v[j]));
  return absl::OkStatus();
}

std::string EncodeBasisFile(const SavedBasis& basis) {
  ByteWriter w;
  PutHeader(w, kBasisMagic);
  w.PutArray(basis.limit_eigenvalues.data(), basis.limit_eigenvalues.size());
  return w.Release();
}

absl::StatusOr<Eigen::VectorXd> DecodeBasisFile(std::string_view bytes) {
  ByteReader r(bytes);
  MESHAE_RETURN_IF_ERROR(GetHeader(r, kBasisMagic));
  std::vector<double> values;
  MESHAE_RETURN_IF_ERROR(r.GetVector(values, kMaxK));
  if (r.remaining() != 0) return absl::DataLossError(absl::StrFormat("%d trailing bytes", r.remaining()));
  return Eigen::Map<const Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
}

std::string EncodeTemplateFile(const BasisTemplate& t) {
  ByteWriter w;
  PutHeader(w, kTemplateMagic);
  w.PutString(t.category);
  w.PutString(t.shape_name);
  PutRow3(w, t.normalization.center);
  w.Put<double>(t.normalization.scale);
  PutRow3(w, t.metric_box.min);
  PutRow3(w, t.metric_box.max);
  w.Put<uint64_t>(t.Ytilde.rows());
  w.Put<uint64_t>(t.Ytilde.cols());
  w.PutArray(t.Ytilde.data(), t.Ytilde.size());  // column-major, as Eigen stores it
  w.PutString(SerializeMeshOperators(t.mesh, t.operators));
  return w.Release();
}

absl::StatusOr<BasisTemplate> DecodeTemplateFile(std::string_view bytes) {
  ByteReader r(bytes);
  MESHAE_RETURN_IF_ERROR(GetHeader(r, kTemplateMagic));
  BasisTemplate t;
  MESHAE_RETURN_IF_ERROR(r.GetString(t.category, kMaxNameBytes));
  MESHAE_RETURN_IF_ERROR(r.GetString(t.shape_name, kMaxNameBytes));
  MESHAE_RETURN_IF_ERROR(GetRow3(r, t.normalization.center));
  MESHAE_RETURN_IF_ERROR(r.Get(t.normalization.scale));
  MESHAE_RETURN_IF_ERROR(GetRow3(r, t.metric_box.min));
  MESHAE_RETURN_IF_ERROR(GetRow3(r, t.metric_box.max));
  uint64_t rows = 0, cols = 0;
  MESHAE_RETURN_IF_ERROR(r.Get(rows));
  MESHAE_RETURN_IF_ERROR(r.Get(cols));
  if (rows > kMaxK || cols > kMaxK) return absl::DataLossError(absl::StrFormat("Ytilde is %d by %d", rows, cols));
  t.Ytilde.resize(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
  MESHAE_RETURN_IF_ERROR(r.GetArray(t.Ytilde.data(), rows * cols));
  std::string blob;
  MESHAE_RETURN_IF_ERROR(r.GetString(blob, r.remaining()));
  if (r.remaining() != 0) return absl::DataLossError(absl::StrFormat("%d trailing bytes", r.remaining()));
  MESHAE_ASSIGN_OR_RETURN(t.operators, DeserializeMeshOperators(blob, &t.mesh));
  return t;
}

// ---------------------------------------------------------------------------------------------------------------
// Manifest.

Json FileEntry(const std::string& name, const std::string& bytes) {
  return Json{{"file", name},
              {"bytes", static_cast<int64_t>(bytes.size())},
              {"xxh3_128", HashBytes(bytes.data(), bytes.size()).Hex()}};
}

Json ConfigToJson(const SavedBasisConfig& c) {
  return Json{{"k1", c.k1},
              {"k2", c.k2},
              {"maps", c.maps},
              {"dataset", c.dataset},
              {"split", c.split},
              {"num_shapes", c.num_shapes},
              {"num_edges", c.num_edges},
              {"consistency_error", c.consistency_error},
              {"clb_constraint_error", c.clb_constraint_error},
              {"created_utc", c.created_utc}};
}

// Strict field access: every key must be present with the right type, and no other key may be there, so that
// a manifest from a newer writer is refused instead of half understood.
class JsonObject {
 public:
  static absl::StatusOr<JsonObject> Make(const Json& j, std::string where) {
    if (!j.is_object()) return absl::InvalidArgumentError(absl::StrCat(where, " is not a JSON object"));
    return JsonObject(j, std::move(where));
  }

  absl::StatusOr<const Json*> Field(const std::string& key) {
    seen_.insert(key);
    const auto it = j_.find(key);
    if (it == j_.end()) return absl::InvalidArgumentError(absl::StrCat(where_, " has no \"", key, "\""));
    return &*it;
  }
  absl::StatusOr<std::string> String(const std::string& key) {
    MESHAE_ASSIGN_OR_RETURN(const Json* v, Field(key));
    if (!v->is_string()) return TypeError(key, "a string");
    return v->get<std::string>();
  }
  absl::StatusOr<int64_t> Int(const std::string& key, int64_t min, int64_t max) {
    MESHAE_ASSIGN_OR_RETURN(const Json* v, Field(key));
    if (!v->is_number_integer()) return TypeError(key, "an integer");
    // Unsigned values above int64's range would wrap in get<int64_t>.
    if (v->is_number_unsigned() && v->get<uint64_t>() > static_cast<uint64_t>(max)) return RangeError(key, min, max);
    const int64_t x = v->get<int64_t>();
    if (x < min || x > max) return RangeError(key, min, max);
    return x;
  }
  absl::StatusOr<double> Double(const std::string& key) {
    MESHAE_ASSIGN_OR_RETURN(const Json* v, Field(key));
    if (!v->is_number()) return TypeError(key, "a number");
    return v->get<double>();
  }
  absl::Status NoOtherKeys() const {
    for (const auto& [key, value] : j_.items()) {
      if (!seen_.count(key)) return absl::InvalidArgumentError(absl::StrCat(where_, " has an unknown key \"", key, "\""));
    }
    return absl::OkStatus();
  }

 private:
  JsonObject(const Json& j, std::string where) : j_(j), where_(std::move(where)) {}
  absl::Status TypeError(const std::string& key, const char* expected) const {
    return absl::InvalidArgumentError(absl::StrCat(where_, ".", key, " is not ", expected));
  }
  absl::Status RangeError(const std::string& key, int64_t min, int64_t max) const {
    return absl::InvalidArgumentError(absl::StrFormat("%s.%s is outside [%d, %d]", where_, key, min, max));
  }

  const Json& j_;
  std::string where_;
  std::set<std::string> seen_;
};

constexpr int64_t kIntMax = std::numeric_limits<int>::max();

absl::StatusOr<SavedBasisConfig> ConfigFromJson(const Json& j) {
  MESHAE_ASSIGN_OR_RETURN(JsonObject o, JsonObject::Make(j, "manifest.json config"));
  SavedBasisConfig c;
  MESHAE_ASSIGN_OR_RETURN(c.k1, o.Int("k1", 0, kIntMax));
  MESHAE_ASSIGN_OR_RETURN(c.k2, o.Int("k2", 0, kIntMax));
  MESHAE_ASSIGN_OR_RETURN(c.maps, o.String("maps"));
  MESHAE_ASSIGN_OR_RETURN(c.dataset, o.String("dataset"));
  MESHAE_ASSIGN_OR_RETURN(c.split, o.String("split"));
  MESHAE_ASSIGN_OR_RETURN(c.num_shapes, o.Int("num_shapes", 0, kIntMax));
  MESHAE_ASSIGN_OR_RETURN(c.num_edges, o.Int("num_edges", 0, kIntMax));
  MESHAE_ASSIGN_OR_RETURN(c.consistency_error, o.Double("consistency_error"));
  MESHAE_ASSIGN_OR_RETURN(c.clb_constraint_error, o.Double("clb_constraint_error"));
  MESHAE_ASSIGN_OR_RETURN(c.created_utc, o.String("created_utc"));
  MESHAE_RETURN_IF_ERROR(o.NoOtherKeys());
  return c;
}

struct FileRef {
  std::string file;
  int64_t bytes = 0;
  std::string xxh3_128;
};

// Reads {"file", "bytes", "xxh3_128"} plus any extra string keys the caller names (a template's category and
// shape). The file name must be the one the writer uses: the manifest never gets to point outside the directory.
absl::StatusOr<FileRef> FileRefFromJson(JsonObject& o, const std::string& expected_name, const std::string& where) {
  FileRef ref;
  MESHAE_ASSIGN_OR_RETURN(ref.file, o.String("file"));
  if (ref.file != expected_name) {
    return absl::InvalidArgumentError(absl::StrCat(where, ".file is \"", ref.file, "\", expected \"", expected_name, "\""));
  }
  MESHAE_ASSIGN_OR_RETURN(ref.bytes, o.Int("bytes", 0, std::numeric_limits<int64_t>::max()));
  MESHAE_ASSIGN_OR_RETURN(ref.xxh3_128, o.String("xxh3_128"));
  return ref;
}

// Reads a data file and verifies it against its manifest entry before anything parses it.
absl::StatusOr<std::string> ReadVerifiedFile(const std::string& dir, const FileRef& ref,
                                             const SavedBasisReadOptions& options) {
  return ReadChecksummedFile(JoinPath(dir, ref.file), ref.bytes, ref.xxh3_128, options.max_file_bytes);
}

// An existing target may be overwritten only when nothing of value to someone else can be lost.
absl::Status CheckReplaceable(const std::string& dir) {
  std::error_code ec;
  const auto status = std::filesystem::symlink_status(dir, ec);
  if (ec || !std::filesystem::exists(status)) return absl::OkStatus();
  if (!std::filesystem::is_directory(status)) {
    return absl::FailedPreconditionError(absl::StrCat(dir, " exists and is not a directory; not replacing it"));
  }
  if (std::filesystem::is_empty(dir, ec) && !ec) return absl::OkStatus();
  absl::StatusOr<std::string> manifest = ReadFileToString(JoinPath(dir, kManifestName), int64_t{16} << 20);
  if (manifest.ok()) {
    const Json j = Json::parse(*manifest, nullptr, /*allow_exceptions=*/false);
    const auto format = j.is_object() ? j.find("format") : j.end();
    if (j.is_object() && format != j.end() && format->is_string() && format->get<std::string>() == kFormat) {
      return absl::OkStatus();
    }
  }
  return absl::FailedPreconditionError(
      absl::StrCat(dir, " exists, is not empty and is not a saved basis (no manifest.json of format ", kFormat,
                   "); not replacing it"));
}

absl::Status WriteStaging(const SavedBasis& basis, const std::string& staging) {
  Json manifest;
  manifest["format"] = kFormat;
  manifest["format_version"] = kFormatVersion;
  manifest["config"] = ConfigToJson(basis.config);
  // Also in basis.bin, bit-exactly; here for people reading the manifest, and checked against it on read.
  manifest["limit_eigenvalues"] = std::vector<double>(basis.limit_eigenvalues.data(),
                                                      basis.limit_eigenvalues.data() + basis.limit_eigenvalues.size());
  const std::string basis_bytes = EncodeBasisFile(basis);
  MESHAE_RETURN_IF_ERROR(WriteFileAtomically(JoinPath(staging, kBasisName), basis_bytes));
  manifest["basis"] = FileEntry(kBasisName, basis_bytes);
  Json templates = Json::array();
  for (size_t i = 0; i < basis.templates.size(); ++i) {
    const BasisTemplate& t = basis.templates[i];
    const std::string name = TemplateFileName(i);
    const std::string bytes = EncodeTemplateFile(t);
    MESHAE_RETURN_IF_ERROR(WriteFileAtomically(JoinPath(staging, name), bytes));
    Json entry = FileEntry(name, bytes);
    entry["category"] = t.category;
    entry["shape"] = t.shape_name;
    templates.push_back(std::move(entry));
  }
  manifest["templates"] = std::move(templates);
  return WriteFileAtomically(JoinPath(staging, kManifestName), manifest.dump(2) + "\n");
}

absl::StatusOr<Json> ReadManifest(const std::string& dir, const SavedBasisReadOptions& options) {
  const std::string path = JoinPath(dir, kManifestName);
  MESHAE_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path, options.max_manifest_bytes));
  Json j = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::DataLossError(absl::StrCat(path, " is not valid JSON"));
  return j;
}

// `listed` is the manifest's copy of the limit eigenvalues, `entry_json` its entry for basis.bin.
absl::StatusOr<Eigen::VectorXd> ReadLimitEigenvalues(const std::string& dir, const Json* listed,
                                                     const Json* entry_json, const SavedBasisReadOptions& options) {
  if (!listed->is_array()) return absl::InvalidArgumentError("manifest.json limit_eigenvalues is not an array");
  MESHAE_ASSIGN_OR_RETURN(JsonObject entry, JsonObject::Make(*entry_json, "manifest.json basis"));
  MESHAE_ASSIGN_OR_RETURN(FileRef ref, FileRefFromJson(entry, kBasisName, "manifest.json basis"));
  MESHAE_RETURN_IF_ERROR(entry.NoOtherKeys());
  MESHAE_ASSIGN_OR_RETURN(std::string bytes, ReadVerifiedFile(dir, ref, options));
  absl::StatusOr<Eigen::VectorXd> values = DecodeBasisFile(bytes);
  const std::string path = JoinPath(dir, kBasisName);
  if (!values.ok()) return Annotate(values.status(), path);
  if (listed->size() != static_cast<size_t>(values->size())) {
    return absl::DataLossError(absl::StrFormat("manifest.json lists %d limit eigenvalues, %s holds %d", listed->size(),
                                               path, values->size()));
  }
  for (Eigen::Index i = 0; i < values->size(); ++i) {
    const Json& v = (*listed)[static_cast<size_t>(i)];
    if (!v.is_number() || v.get<double>() != (*values)[i]) {
      return absl::DataLossError(absl::StrFormat("manifest.json limit_eigenvalues[%d] = %s disagrees with %s (%.17g)",
                                                 i, v.dump(), path, (*values)[i]));
    }
  }
  return values;
}

absl::StatusOr<BasisTemplate> ReadTemplate(const std::string& dir, const Json& entry_json, size_t i,
                                           const SavedBasisReadOptions& options) {
  const std::string where = absl::StrCat("manifest.json templates[", i, "]");
  MESHAE_ASSIGN_OR_RETURN(JsonObject entry, JsonObject::Make(entry_json, where));
  const std::string name = TemplateFileName(i);
  MESHAE_ASSIGN_OR_RETURN(FileRef ref, FileRefFromJson(entry, name, where));
  MESHAE_ASSIGN_OR_RETURN(std::string category, entry.String("category"));
  MESHAE_ASSIGN_OR_RETURN(std::string shape, entry.String("shape"));
  MESHAE_RETURN_IF_ERROR(entry.NoOtherKeys());
  MESHAE_ASSIGN_OR_RETURN(std::string bytes, ReadVerifiedFile(dir, ref, options));
  const std::string path = JoinPath(dir, name);
  absl::StatusOr<BasisTemplate> t = DecodeTemplateFile(bytes);
  if (!t.ok()) return Annotate(t.status(), path);
  if (t->category != category || t->shape_name != shape) {
    return absl::DataLossError(absl::StrCat(path, " holds category \"", t->category, "\" shape \"", t->shape_name,
                                            "\", manifest.json says \"", category, "\" shape \"", shape, "\""));
  }
  return t;
}

}  // namespace

absl::StatusOr<int> SavedBasis::TemplateIndex(const std::string& category) const {
  std::vector<std::string> categories;
  for (size_t i = 0; i < templates.size(); ++i) {
    if (templates[i].category == category) return static_cast<int>(i);
    categories.push_back(templates[i].category);
  }
  return absl::NotFoundError(absl::StrCat("no template for category ", Quoted(category), "; the basis has: ",
                                          categories.empty() ? "none" : absl::StrJoin(categories, ", ")));
}

absl::Status CheckSavedBasis(const SavedBasis& basis) {
  MESHAE_RETURN_IF_ERROR(CheckConfig(basis.config));
  if (basis.limit_eigenvalues.size() != basis.config.k2) {
    return absl::InvalidArgumentError(absl::StrFormat("limit_eigenvalues has %d entries, expected k2 = %d",
                                                      basis.limit_eigenvalues.size(), basis.config.k2));
  }
  if (!basis.limit_eigenvalues.allFinite()) {
    return absl::InvalidArgumentError("limit_eigenvalues has non-finite entries");
  }
  if (basis.templates.empty()) return absl::InvalidArgumentError("templates: the basis has no template");
  std::set<std::string> categories;
  for (size_t i = 0; i < basis.templates.size(); ++i) {
    MESHAE_RETURN_IF_ERROR(CheckTemplate(basis.templates[i], i, basis.config));
    if (!categories.insert(basis.templates[i].category).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("templates[", i, "]: duplicate category \"", basis.templates[i].category, "\""));
    }
  }
  return absl::OkStatus();
}

absl::Status WriteSavedBasis(const SavedBasis& basis, const std::string& dir) {
  MESHAE_RETURN_IF_ERROR(CheckSavedBasis(basis));
  MESHAE_RETURN_IF_ERROR(CheckReplaceable(dir));
  MESHAE_ASSIGN_OR_RETURN(const std::string staging, MakeStagingDirectory(dir));
  absl::Status s = WriteStaging(basis, staging);
  if (s.ok()) s = PublishDirectory(staging, dir);
  if (!s.ok()) {
    // After a successful publish the staging name no longer exists; after a failure it must not linger.
    (void)RemoveDirectoryRecursively(staging);
  }
  return s;
}

absl::StatusOr<SavedBasis> ReadSavedBasis(const std::string& dir, const SavedBasisReadOptions& options) {
  struct stat st;
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
    return absl::NotFoundError(absl::StrCat("saved basis directory ", dir, " does not exist"));
  }
  MESHAE_ASSIGN_OR_RETURN(const Json manifest_json, ReadManifest(dir, options));
  MESHAE_ASSIGN_OR_RETURN(JsonObject manifest, JsonObject::Make(manifest_json, "manifest.json"));
  MESHAE_ASSIGN_OR_RETURN(const std::string format, manifest.String("format"));
  if (format != kFormat) {
    return absl::InvalidArgumentError(
        absl::StrCat("manifest.json format is \"", format, "\", expected \"", kFormat, "\""));
  }
  MESHAE_ASSIGN_OR_RETURN(const int64_t version, manifest.Int("format_version", 0, kIntMax));
  if (version != kFormatVersion) {
    return absl::InvalidArgumentError(
        absl::StrFormat("manifest.json format_version is %d, this build reads %d", version, kFormatVersion));
  }
  SavedBasis basis;
  MESHAE_ASSIGN_OR_RETURN(const Json* config, manifest.Field("config"));
  MESHAE_ASSIGN_OR_RETURN(basis.config, ConfigFromJson(*config));
  MESHAE_ASSIGN_OR_RETURN(const Json* templates, manifest.Field("templates"));
  if (!templates->is_array()) return absl::InvalidArgumentError("manifest.json templates is not an array");
  MESHAE_ASSIGN_OR_RETURN(const Json* limit_eigenvalues, manifest.Field("limit_eigenvalues"));
  MESHAE_ASSIGN_OR_RETURN(const Json* basis_entry, manifest.Field("basis"));
  // Refuse unknown keys before touching the data files: a newer manifest may change their meaning.
  MESHAE_RETURN_IF_ERROR(manifest.NoOtherKeys());
  MESHAE_ASSIGN_OR_RETURN(basis.limit_eigenvalues, ReadLimitEigenvalues(dir, limit_eigenvalues, basis_entry, options));
  for (size_t i = 0; i < templates->size(); ++i) {
    MESHAE_ASSIGN_OR_RETURN(BasisTemplate t, ReadTemplate(dir, (*templates)[i], i, options));
    basis.templates.push_back(std::move(t));
  }
  if (absl::Status s = CheckSavedBasis(basis); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(JoinPath(dir, kManifestName), ": ", s.message()));
  }
  return basis;
}

}  // namespace meshae
