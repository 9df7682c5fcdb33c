#include "core/store/model_store.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <set>
#include <system_error>
#include <utility>

#include <nlohmann/json.hpp>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "core/common/content_hash.h"
#include "core/common/file_util.h"
#include "core/common/json_depth.h"
#include "core/common/quoted.h"
#include "core/common/status_macros.h"
#include "core/common/utc_time.h"
#include "spdlog/spdlog.h"

// Choices made here (see also model_store.h):
//  - Staging: a version is built in "<store>/<name>/.<version>.tmp-<pid>-<random>" (MakeStagingDirectory on the
//    dot-prefixed sibling), so Rescan ignores it (leading '.'). Publish holds an exclusive flock on
//    "<store>/<name>/.publish.lock" while it works, which serialises publishes of one model across processes on
//    one host; under that lock, staging directories of that model left by a crash (".*.tmp-*") are removed.
//  - No overwrite: the final rename is PublishDirectoryNoReplace (renameat2 RENAME_NOREPLACE), so even a
//    publisher that ignores the lock cannot replace an existing version; a lost race is FailedPrecondition.
//  - Before the rename the staging directory is verified and loaded exactly as Rescan would, so a version that
//    would be refused never becomes visible.
//  - Refused versions stay refused until their directory changes: the reason is kept with a fingerprint (path,
//    type, inode, size and mtime of everything in the version directory, recursively); a Rescan re-tries only when
//    it differs. So a plain copy into the store that was scanned before its last file landed is loaded once it has;
//    the walk costs a stat per file of a refused version per rescan, a handful of files.
//  - Loaded versions are immutable: Rescan never reloads a loaded version, only forgets it when its directory
//    disappears. Holders of a shared_ptr keep using what they hold.
//  - Version directory names must be canonical decimals ("1", not "01"); anything else that does not start
//    with '.' is ignored by Rescan and by version numbering.

namespace meshae {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

constexpr char kManifestFile[] = "manifest.json";
constexpr char kFormat[] = "meshae-model";
// 2 added "manifest_xxh3_128"; 1 (without it) is still read.
constexpr int kFormatVersion = 2;
constexpr int kOldestReadFormatVersion = 1;
constexpr char kManifestChecksumKey[] = "manifest_xxh3_128";
constexpr size_t kMaxNameLength = 64;
constexpr int64_t kMaxVersion = int64_t{1} << 53;
// <store>/<name>/.last_version: the highest version number Publish ever handed out for the model, so that a
// version removed from disk never gets its number back (a client holding codes of "v2" must never meet another v2).
constexpr char kLastVersionFile[] = ".last_version";

std::string JoinPath(const std::string& a, const std::string& b) { return a.empty() ? b : absl::StrCat(a, "/", b); }

std::string VersionKey(const std::string& name, int64_t version) { return absl::StrCat(name, "/", version); }

// A canonical positive decimal, at most kMaxVersion; 0 for anything else.
int64_t ParseVersionName(const std::string& s) {
  if (s.empty() || s.size() > 16 || s[0] == '0') return 0;
  int64_t v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return 0;
    v = v * 10 + (c - '0');
  }
  return v <= kMaxVersion ? v : 0;
}

absl::Status FsError(const std::string& what, const std::string& path, const std::error_code& ec) {
  const std::string message = absl::StrCat(what, " ", path, ": ", ec.message());
  if (ec == std::errc::no_such_file_or_directory) return absl::NotFoundError(message);
  if (ec == std::errc::permission_denied) return absl::PermissionDeniedError(message);
  return absl::InternalError(message);
}

// Every subdirectory name of `dir` (not following symlinks), unsorted.
absl::StatusOr<std::vector<std::string>> ListSubdirectories(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code sec;
    const fs::file_status st = it->symlink_status(sec);
    if (!sec && fs::is_directory(st)) names.push_back(it->path().filename().string());
  }
  if (ec) return FsError("cannot list", dir, ec);
  return names;
}

// The numeric version directories of a model directory.
absl::StatusOr<std::vector<int64_t>> ListVersionDirectories(const std::string& model_dir) {
  MESHAE_ASSIGN_OR_RETURN(std::vector<std::string> names, ListSubdirectories(model_dir));
  std::vector<int64_t> versions;
  for (const std::string& n : names) {
    if (const int64_t v = ParseVersionName(n); v > 0) versions.push_back(v);
  }
  return versions;
}

// Regular files under `dir`, as relative paths with '/' separators; manifest.json at the top is left out.
// Anything that is neither a regular file nor a directory (symlinks included) is refused, so that nothing listed
// can point outside the version directory.
absl::StatusOr<std::set<std::string>> ListRegularFiles(const std::string& dir) {
  std::set<std::string> files;
  std::error_code ec;
  const fs::path base(dir);
  for (fs::recursive_directory_iterator it(base, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code sec;
    const fs::file_status st = it->symlink_status(sec);
    if (sec) return FsError("cannot stat", it->path().string(), sec);
    const std::string rel = it->path().lexically_relative(base).generic_string();
    if (fs::is_directory(st)) continue;
    if (!fs::is_regular_file(st)) {
      return absl::DataLossError(absl::StrCat(JoinPath(dir, rel), " is not a regular file or directory"));
    }
    if (rel == kManifestFile) continue;
    files.insert(rel);
  }
  if (ec) return FsError("cannot list", dir, ec);
  return files;
}

// A listed path: relative, normalised (no empty, "." or ".." component), so it stays inside the directory.
absl::Status CheckListedPath(const std::string& path) {
  if (path.empty()) return absl::InvalidArgumentError("manifest.json lists an empty path");
  if (path.front() == '/') return absl::InvalidArgumentError(absl::StrCat("manifest.json lists absolute path ", path));
  for (absl::string_view part : absl::StrSplit(path, '/')) {
    if (part.empty() || part == "." || part == "..") {
      return absl::InvalidArgumentError(absl::StrCat("manifest.json lists path ", path,
                                                     ", which is not a normalised relative path inside the directory"));
    }
  }
  if (path.find('\0') != std::string::npos) {
    return absl::InvalidArgumentError("manifest.json lists a path containing a NUL byte");
  }
  if (path == kManifestFile) return absl::InvalidArgumentError("manifest.json lists itself");
  return absl::OkStatus();
}

bool IsLowerHex32(const std::string& s) {
  if (s.size() != 32) return false;
  for (char c : s) {
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  }
  return true;
}

// Parses `text` as a JSON object (for a ModelManifest section) and returns it.
absl::StatusOr<Json> ParseObjectSection(const std::string& text, const std::string& what) {
  Json j = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(what, " is not valid JSON"));
  if (!j.is_object()) return absl::InvalidArgumentError(absl::StrCat(what, " must be a JSON object"));
  return j;
}

struct FileEntry {
  std::string path;
  int64_t bytes = 0;
  std::string xxh3_128;
};

absl::StatusOr<FileEntry> HashFile(const std::string& dir, const std::string& rel, int64_t max_bytes) {
  const std::string path = JoinPath(dir, rel);
  absl::StatusOr<std::string> bytes = ReadFileToString(path, max_bytes);
  if (!bytes.ok()) return Annotate(bytes.status(), path);
  return FileEntry{rel, static_cast<int64_t>(bytes->size()), HashBytes(bytes->data(), bytes->size()).Hex()};
}

// The fields of a manifest other than "files", checked.
absl::StatusOr<ModelManifest> ManifestFromJson(const Json& j) {
  static const std::set<std::string> kKeys = {"format", "format_version", "name",    "version", "kind",
                                              "created_utc", "config",     "training", "metrics", "files"};
  if (!j.is_object()) return absl::InvalidArgumentError("manifest.json is not a JSON object");
  for (const auto& [key, value] : j.items()) {
    if (!kKeys.count(key) && key != kManifestChecksumKey) {
      return absl::InvalidArgumentError(absl::StrCat("manifest.json has unknown key ", Quoted(key)));
    }
  }
  for (const std::string& key : kKeys) {
    if (!j.contains(key)) return absl::InvalidArgumentError(absl::StrCat("manifest.json lacks \"", key, "\""));
  }
  const auto string_field = [&](const char* key) -> absl::StatusOr<std::string> {
    const Json& v = j.at(key);
    if (!v.is_string()) return absl::InvalidArgumentError(absl::StrCat("manifest.json \"", key, "\" must be a string"));
    return v.get<std::string>();
  };
  MESHAE_ASSIGN_OR_RETURN(const std::string format, string_field("format"));
  if (format != kFormat) {
    return absl::InvalidArgumentError(absl::StrCat("manifest.json format is \"", format, "\", expected \"", kFormat, "\""));
  }
  const Json& fv = j.at("format_version");
  if (!fv.is_number_integer() || fv.get<int64_t>() < kOldestReadFormatVersion ||
      fv.get<int64_t>() > kFormatVersion) {
    return absl::InvalidArgumentError(absl::StrCat("manifest.json format_version is ", Quoted(fv.dump()),
                                                   ", this build reads ", kOldestReadFormatVersion, " to ",
                                                   kFormatVersion));
  }
  if (fv.get<int64_t>() >= 2 && !j.contains(kManifestChecksumKey)) {
    return absl::InvalidArgumentError(absl::StrCat("manifest.json lacks \"", kManifestChecksumKey, "\""));
  }
  ModelManifest m;
  MESHAE_ASSIGN_OR_RETURN(m.name, string_field("name"));
  MESHAE_RETURN_IF_ERROR(Annotate(CheckModelName(m.name), "manifest.json name"));
  const Json& version = j.at("version");
  if (!version.is_number_integer() || version.get<int64_t>() < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("manifest.json version is ", version.dump(), ", expected a positive integer"));
  }
  m.version = version.get<int64_t>();
  MESHAE_ASSIGN_OR_RETURN(m.kind, string_field("kind"));
  if (m.kind.empty()) return absl::InvalidArgumentError("manifest.json kind is empty");
  MESHAE_ASSIGN_OR_RETURN(m.created_utc, string_field("created_utc"));
  for (const auto& [key, out] : {std::pair<const char*, std::string*>{"config", &m.config_json},
                                 {"training", &m.training_json},
                                 {"metrics", &m.metrics_json}}) {
    const Json& v = j.at(key);
    if (!v.is_object()) return absl::InvalidArgumentError(absl::StrCat("manifest.json \"", key, "\" must be an object"));
    *out = v.dump();
  }
  return m;
}

absl::StatusOr<std::vector<FileEntry>> FilesFromJson(const Json& files, int64_t max_file_bytes) {
  if (!files.is_array()) return absl::InvalidArgumentError("manifest.json \"files\" must be an array");
  std::vector<FileEntry> entries;
  std::set<std::string> seen;
  for (size_t i = 0; i < files.size(); ++i) {
    const Json& f = files[i];
    const std::string where = absl::StrCat("manifest.json files[", i, "]");
    if (!f.is_object()) return absl::InvalidArgumentError(absl::StrCat(where, " must be an object"));
    for (const auto& [key, value] : f.items()) {
      if (key != "path" && key != "bytes" && key != "xxh3_128") {
        return absl::InvalidArgumentError(absl::StrCat(where, " has unknown key \"", key, "\""));
      }
    }
    if (!f.contains("path") || !f["path"].is_string()) {
      return absl::InvalidArgumentError(absl::StrCat(where, " needs a string \"path\""));
    }
    FileEntry e;
    e.path = f["path"].get<std::string>();
    MESHAE_RETURN_IF_ERROR(CheckListedPath(e.path));
    if (!seen.insert(e.path).second) {
      return absl::InvalidArgumentError(absl::StrCat("manifest.json lists ", e.path, " twice"));
    }
    if (!f.contains("bytes") || !f["bytes"].is_number_integer() || f["bytes"].get<int64_t>() < 0) {
      return absl::InvalidArgumentError(absl::StrCat(where, " (", e.path, ") needs a non-negative integer \"bytes\""));
    }
    e.bytes = f["bytes"].get<int64_t>();
    if (e.bytes > max_file_bytes) {
      return absl::ResourceExhaustedError(
          absl::StrCat(e.path, " is listed with ", e.bytes, " bytes, over the cap of ", max_file_bytes));
    }
    if (!f.contains("xxh3_128") || !f["xxh3_128"].is_string() || !IsLowerHex32(f["xxh3_128"].get<std::string>())) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, " (", e.path, ") needs \"xxh3_128\": 32 lowercase hex digits"));
    }
    e.xxh3_128 = f["xxh3_128"].get<std::string>();
    entries.push_back(std::move(e));
  }
  return entries;
}

// XXH3-128 of the compact JSON of `j` without kManifestChecksumKey. nlohmann::json keeps object keys sorted and
// prints numbers so that they read back exactly, so the same manifest always gives the same text.
std::string ManifestChecksumOf(Json j) {
  j.erase(kManifestChecksumKey);
  const std::string text = j.dump();
  return HashBytes(text.data(), text.size()).Hex();
}

// DataLoss when a manifest that carries a checksum does not match it: damage that leaves valid JSON (a changed
// kind, a changed config value) is refused, not served.
absl::Status CheckManifestChecksum(const Json& j, const std::string& manifest_path) {
  const auto recorded = j.find(kManifestChecksumKey);
  if (recorded == j.end()) return absl::OkStatus();  // format version 1
  if (!recorded->is_string() || !IsLowerHex32(recorded->get<std::string>())) {
    return absl::InvalidArgumentError(
        absl::StrCat(manifest_path, ": \"", kManifestChecksumKey, "\" must be 32 lowercase hex digits"));
  }
  if (recorded->get<std::string>() != ManifestChecksumOf(j)) {
    return absl::DataLossError(absl::StrCat(manifest_path, " does not match its own checksum (",
                                            kManifestChecksumKey, "): it was changed after it was written"));
  }
  return absl::OkStatus();
}

Json ManifestToJson(const ModelManifest& m, const Json& config, const Json& training, const Json& metrics,
                    const std::vector<FileEntry>& files) {
  Json list = Json::array();
  for (const FileEntry& f : files) list.push_back({{"path", f.path}, {"bytes", f.bytes}, {"xxh3_128", f.xxh3_128}});
  Json j{{"format", kFormat},   {"format_version", kFormatVersion},
         {"name", m.name},      {"version", m.version},
         {"kind", m.kind},      {"created_utc", m.created_utc},
         {"config", config},    {"training", training},
         {"metrics", metrics},  {"files", std::move(list)}};
  j[kManifestChecksumKey] = ManifestChecksumOf(j);
  return j;
}

// Path, type, inode, size and mtime of the version directory and of everything under it (not following links): a
// refused version is re-tried when any of it changes. "-;" when the directory is gone.
std::string Fingerprint(const std::string& dir) {
  std::vector<std::string> entries;
  const auto add = [&entries](const std::string& rel, const std::string& path) {
    struct stat st;
    if (::lstat(path.c_str(), &st) != 0) return false;
    entries.push_back(absl::StrCat(rel, "|", st.st_mode, ":", st.st_ino, ":", st.st_size, ":", st.st_mtim.tv_sec,
                                   ".", st.st_mtim.tv_nsec));
    return true;
  };
  if (!add(".", dir)) return "-;";
  std::error_code ec;
  const fs::path base(dir);
  for (fs::recursive_directory_iterator it(base, ec), end; !ec && it != end; it.increment(ec)) {
    add(it->path().lexically_relative(base).generic_string(), it->path().string());
  }
  if (ec) entries.push_back(absl::StrCat("error:", ec.value()));
  std::sort(entries.begin(), entries.end());  // directory order is not stable across file systems
  return absl::StrJoin(entries, ";");
}

// An exclusive flock on <model_dir>/.publish.lock, released on destruction.
class PublishLock {
 public:
  static absl::StatusOr<PublishLock> Acquire(const std::string& model_dir) {
    const std::string path = JoinPath(model_dir, ".publish.lock");
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) return absl::InternalError(absl::StrCat("cannot open ", path, ": ", std::strerror(errno)));
    while (::flock(fd, LOCK_EX) != 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      return absl::InternalError(absl::StrCat("cannot lock ", path, ": ", std::strerror(err)));
    }
    return PublishLock(fd);
  }
  PublishLock(PublishLock&& o) noexcept : fd_(std::exchange(o.fd_, -1)) {}
  PublishLock& operator=(PublishLock&&) = delete;
  ~PublishLock() {
    if (fd_ >= 0) ::close(fd_);  // closing drops the flock
  }

 private:
  explicit PublishLock(int fd) : fd_(fd) {}
  int fd_;
};

// The high-water mark of kLastVersionFile; 0 when there is none. A damaged mark is logged and ignored: the version
// directories still bound the next number, and publishing must not stop over it.
int64_t ReadLastVersion(const std::string& model_dir) {
  const std::string path = JoinPath(model_dir, kLastVersionFile);
  if (!fs::exists(path)) return 0;
  absl::StatusOr<std::string> text = ReadFileToString(path, 64);
  const int64_t v = text.ok() ? ParseVersionName(std::string(absl::StripAsciiWhitespace(*text))) : 0;
  if (v <= 0) spdlog::warn("model store: ignoring unreadable {}", path);
  return std::max<int64_t>(v, 0);
}

// Removes ".<anything>.tmp-*" directories in model_dir: staging left by a crashed publish. Only called under
// the model's PublishLock, so no live publish (that takes the lock) owns them.
void RemoveStaleStaging(const std::string& model_dir) {
  absl::StatusOr<std::vector<std::string>> names = ListSubdirectories(model_dir);
  if (!names.ok()) return;
  for (const std::string& n : *names) {
    if (n.size() > 1 && n[0] == '.' && n.find(".tmp-") != std::string::npos) {
      const std::string path = JoinPath(model_dir, n);
      if (absl::Status s = RemoveDirectoryRecursively(path); !s.ok()) {
        spdlog::warn("model store: cannot remove stale staging directory {}: {}", path, std::string(s.message()));
      } else {
        spdlog::info("model store: removed stale staging directory {}", path);
      }
    }
  }
}

// Fills `staging` with everything a version holds: the basis, the kind's files, then the manifest listing them.
absl::Status WriteVersionContents(const std::string& staging, const ModelManifest& manifest, const SavedBasis* basis,
                                  const ModelStore::FileWriter& write_files, int64_t max_file_bytes) {
  MESHAE_ASSIGN_OR_RETURN(const Json config, ParseObjectSection(manifest.config_json, "manifest config"));
  MESHAE_ASSIGN_OR_RETURN(const Json training, ParseObjectSection(manifest.training_json, "manifest training"));
  MESHAE_ASSIGN_OR_RETURN(const Json metrics, ParseObjectSection(manifest.metrics_json, "manifest metrics"));
  if (basis != nullptr) {
    MESHAE_RETURN_IF_ERROR(Annotate(WriteSavedBasis(*basis, JoinPath(staging, "basis")), "writing the basis"));
  }
  if (write_files) MESHAE_RETURN_IF_ERROR(Annotate(write_files(staging), "writing the model files"));
  MESHAE_ASSIGN_OR_RETURN(const std::set<std::string> present, ListRegularFiles(staging));
  {
    struct stat st;
    if (::lstat(JoinPath(staging, kManifestFile).c_str(), &st) == 0) {
      return absl::InvalidArgumentError("the model files must not include manifest.json; Publish writes it");
    }
  }
  std::vector<FileEntry> files;
  for (const std::string& rel : present) {
    MESHAE_RETURN_IF_ERROR(CheckListedPath(rel));
    MESHAE_ASSIGN_OR_RETURN(FileEntry e, HashFile(staging, rel, max_file_bytes));
    files.push_back(std::move(e));
  }
  MESHAE_RETURN_IF_ERROR(WriteFileAtomically(JoinPath(staging, kManifestFile),
                                               ManifestToJson(manifest, config, training, metrics, files).dump(2)));
  return absl::OkStatus();
}

}  // namespace

absl::Status CheckModelName(const std::string& name) {
  if (name.empty()) return absl::InvalidArgumentError("model name is empty");
  if (name.size() > kMaxNameLength) {
    return absl::InvalidArgumentError(
        absl::StrCat("model name is ", name.size(), " characters long, the limit is ", kMaxNameLength));
  }
  for (size_t i = 0; i < name.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(name[i]);
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
                    c == '.' || c == '-';
    if (!ok) {
      return absl::InvalidArgumentError(absl::StrCat("model name ", Quoted(name), " has character 0x",
                                                     absl::Hex(c, absl::kZeroPad2), " at offset ", i,
                                                     "; allowed are [A-Za-z0-9_.-]"));
    }
  }
  if (name[0] == '.' || name[0] == '-') {
    return absl::InvalidArgumentError(absl::StrCat("model name ", Quoted(name), " must not start with ", Quoted(name.substr(0, 1))));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::string> ManifestChecksum(const std::string& manifest_json) {
  const Json j = Json::parse(manifest_json, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) return absl::InvalidArgumentError("the manifest is not a JSON object");
  return ManifestChecksumOf(j);
}

absl::StatusOr<std::string> ReadListedModelFile(const StoredModel& model, const std::string& relative_path,
                                                int64_t max_bytes) {
  const auto it = model.files.find(relative_path);
  const std::string path = JoinPath(model.directory, relative_path);
  if (it == model.files.end()) {
    return absl::NotFoundError(absl::StrCat(path, " is not listed in the model's manifest.json"));
  }
  return ReadChecksummedFile(path, it->second.bytes, it->second.xxh3_128, max_bytes);
}

absl::StatusOr<ModelManifest> ReadAndVerifyModelDirectory(const std::string& dir, const ModelStoreOptions& options,
                                                          std::map<std::string, ListedFile>* files) {
  const std::string manifest_path = JoinPath(dir, kManifestFile);
  absl::StatusOr<std::string> text = ReadFileToString(manifest_path, options.max_manifest_bytes);
  if (!text.ok()) return Annotate(text.status(), manifest_path);
  MESHAE_RETURN_IF_ERROR(CheckJsonDepth(*text, manifest_path.c_str()));
  const Json j = Json::parse(*text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(manifest_path, " is not valid JSON"));
  absl::StatusOr<ModelManifest> manifest = ManifestFromJson(j);
  if (!manifest.ok()) return Annotate(manifest.status(), dir);
  absl::StatusOr<std::vector<FileEntry>> listed = FilesFromJson(j.at("files"), options.max_file_bytes);
  if (!listed.ok()) return Annotate(listed.status(), dir);
  MESHAE_RETURN_IF_ERROR(CheckManifestChecksum(j, manifest_path));

  MESHAE_ASSIGN_OR_RETURN(const std::set<std::string> present, ListRegularFiles(dir));
  std::set<std::string> listed_paths;
  for (const FileEntry& e : *listed) listed_paths.insert(e.path);
  for (const std::string& p : present) {
    if (!listed_paths.count(p)) {
      return absl::DataLossError(absl::StrCat(JoinPath(dir, p), " is not listed in manifest.json"));
    }
  }
  for (const FileEntry& e : *listed) {
    const std::string path = JoinPath(dir, e.path);
    if (!present.count(e.path)) {
      return absl::DataLossError(absl::StrCat(path, " is listed in manifest.json but missing"));
    }
    if (absl::Status s = ReadChecksummedFile(path, e.bytes, e.xxh3_128, options.max_file_bytes).status(); !s.ok()) {
      return s;
    }
  }
  if (files != nullptr) {
    files->clear();
    for (const FileEntry& e : *listed) (*files)[e.path] = ListedFile{e.bytes, e.xxh3_128};
  }
  return manifest;
}

ModelStore::ModelStore(std::string root, ModelStoreOptions options)
    : root_(std::move(root)), options_(std::move(options)) {}

absl::StatusOr<std::unique_ptr<ModelStore>> ModelStore::Open(const std::string& root, ModelStoreOptions options) {
  if (root.empty()) return absl::InvalidArgumentError("model store root is empty");
  std::string r = root;
  while (r.size() > 1 && r.back() == '/') r.pop_back();
  std::error_code ec;
  const fs::file_status st = fs::status(r, ec);
  if (fs::exists(st)) {
    if (!fs::is_directory(st)) return absl::FailedPreconditionError(absl::StrCat("model store ", r, " is not a directory"));
  } else {
    const fs::path parent = fs::path(r).parent_path();
    if (!parent.empty() && !fs::is_directory(parent, ec)) {
      return absl::NotFoundError(absl::StrCat("parent directory ", parent.string(), " of model store ", r,
                                              " does not exist"));
    }
    if (::mkdir(r.c_str(), 0755) != 0 && errno != EEXIST) {
      return absl::InternalError(absl::StrCat("cannot create model store ", r, ": ", std::strerror(errno)));
    }
  }
  return std::unique_ptr<ModelStore>(new ModelStore(std::move(r), std::move(options)));
}

absl::StatusOr<std::shared_ptr<const StoredModel>> ModelStore::LoadDirectory(const std::string& dir,
                                                                            const std::string& name,
                                                                            int64_t version) const {
  MESHAE_ASSIGN_OR_RETURN(std::shared_ptr<const StoredModel> model, LoadModelDirectory(dir, options_));
  if (model->manifest.name != name) {
    return absl::InvalidArgumentError(absl::StrCat(dir, ": manifest.json name is \"", model->manifest.name,
                                                   "\" but the directory is model \"", name, "\""));
  }
  if (model->manifest.version != version) {
    return absl::InvalidArgumentError(absl::StrCat(dir, ": manifest.json version is ", model->manifest.version,
                                                   " but the directory is version ", version));
  }
  return model;
}

bool ModelStore::VersionDirectoryExists(const std::string& name, int64_t version) const {
  struct stat st;
  return ::lstat(JoinPath(JoinPath(root_, name), std::to_string(version)).c_str(), &st) == 0;
}

absl::StatusOr<std::shared_ptr<const StoredModel>> ModelStore::LoadVersion(const std::string& name,
                                                                          int64_t version) const {
  return LoadDirectory(JoinPath(JoinPath(root_, name), std::to_string(version)), name, version);
}

absl::Status ModelStore::Rescan() {
  MESHAE_ASSIGN_OR_RETURN(std::vector<std::string> model_names, ListSubdirectories(root_));
  // What is on disk: name -> versions.
  std::map<std::string, std::set<int64_t>> on_disk;
  for (const std::string& name : model_names) {
    if (!name.empty() && name[0] == '.') continue;
    if (absl::Status s = CheckModelName(name); !s.ok()) {
      bool first;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        first = warned_names_.insert(name).second;
      }
      if (first) spdlog::warn("model store {}: skipping directory {}: {}", root_, name, std::string(s.message()));
      continue;
    }
    absl::StatusOr<std::vector<int64_t>> versions = ListVersionDirectories(JoinPath(root_, name));
    if (!versions.ok()) {
      if (absl::IsNotFound(versions.status())) continue;  // removed while we looked
      spdlog::warn("model store {}: cannot list model {}: {}", root_, name, std::string(versions.status().message()));
      continue;
    }
    on_disk[name].insert(versions->begin(), versions->end());
  }

  // Decide what to load under the lock, load outside it (reading a basis takes time), then insert.
  struct Candidate {
    std::string name;
    int64_t version;
    std::string fingerprint;
  };
  std::vector<Candidate> candidates;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (auto it = models_.begin(); it != models_.end();) {
      const auto disk = on_disk.find(it->first);
      for (auto v = it->second.begin(); v != it->second.end();) {
        // Absent from the listing and from the disk now: a version Publish inserted after the listing was taken
        // is in models_ but not in on_disk, and must not be dropped.
        if ((disk == on_disk.end() || !disk->second.count(v->first)) && !VersionDirectoryExists(it->first, v->first)) {
          spdlog::info("model store {}: {} version {} disappeared; no longer served", root_, it->first, v->first);
          v = it->second.erase(v);
        } else {
          ++v;
        }
      }
      it = it->second.empty() ? models_.erase(it) : std::next(it);
    }
    for (auto it = refused_.begin(); it != refused_.end();) {
      const auto disk = on_disk.find(it->second.name);
      if ((disk == on_disk.end() || !disk->second.count(it->second.version)) &&
          !VersionDirectoryExists(it->second.name, it->second.version)) {
        refused_fingerprints_.erase(it->first);
        it = refused_.erase(it);
      } else {
        ++it;
      }
    }
    for (const auto& [name, versions] : on_disk) {
      const auto loaded = models_.find(name);
      for (int64_t v : versions) {
        if (loaded != models_.end() && loaded->second.count(v)) continue;
        const std::string key = VersionKey(name, v);
        std::string fp = Fingerprint(JoinPath(JoinPath(root_, name), std::to_string(v)));
        const auto refused_fp = refused_fingerprints_.find(key);
        if (refused_fp != refused_fingerprints_.end() && refused_fp->second == fp) continue;
        candidates.push_back({name, v, std::move(fp)});
      }
    }
  }

  for (const Candidate& c : candidates) {
    absl::StatusOr<std::shared_ptr<const StoredModel>> model = LoadVersion(c.name, c.version);
    const std::string key = VersionKey(c.name, c.version);
    std::lock_guard<std::mutex> lock(mutex_);
    if (model.ok()) {
      models_[c.name].emplace(c.version, std::move(*model));  // keeps one a concurrent Rescan/Publish inserted
      refused_.erase(key);
      refused_fingerprints_.erase(key);
      spdlog::info("model store {}: loaded {} version {}", root_, c.name, c.version);
      continue;
    }
    if (absl::IsNotFound(model.status()) &&
        Fingerprint(JoinPath(JoinPath(root_, c.name), std::to_string(c.version))) == "-;") {
      continue;  // the directory went away while loading: nothing to refuse
    }
    const std::string reason(model.status().message());
    const auto it = refused_.find(key);
    if (it == refused_.end() || it->second.reason != reason) {
      spdlog::warn("model store {}: refusing {} version {}: {}", root_, c.name, c.version, reason);
    }
    refused_[key] = RefusedVersion{c.name, c.version, reason};
    refused_fingerprints_[key] = c.fingerprint;
  }
  return absl::OkStatus();
}

absl::StatusOr<std::shared_ptr<const StoredModel>> ModelStore::Get(const std::string& name, int64_t version) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = models_.find(name);
  if (it == models_.end() || it->second.empty()) {
    return absl::NotFoundError(absl::StrCat("no model named ", Quoted(name), " in store ", root_));
  }
  if (version == 0) return it->second.rbegin()->second;
  const auto v = it->second.find(version);
  if (v == it->second.end()) {
    std::vector<int64_t> available;
    for (const auto& [n, m] : it->second) available.push_back(n);
    return absl::NotFoundError(absl::StrCat("model ", Quoted(name), " has no version ", version,
                                            "; available versions: ", absl::StrJoin(available, ", ")));
  }
  return v->second;
}

std::vector<std::shared_ptr<const StoredModel>> ModelStore::List() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::shared_ptr<const StoredModel>> out;
  for (const auto& [name, versions] : models_) {
    if (!versions.empty()) out.push_back(versions.rbegin()->second);
  }
  return out;
}

std::vector<int64_t> ModelStore::Versions(const std::string& name) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<int64_t> out;
  const auto it = models_.find(name);
  if (it != models_.end()) {
    for (const auto& [v, m] : it->second) out.push_back(v);
  }
  return out;
}

std::vector<RefusedVersion> ModelStore::Refused() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<RefusedVersion> out;
  for (const auto& [key, r] : refused_) out.push_back(r);
  return out;
}

absl::StatusOr<std::shared_ptr<const StoredModel>> ModelStore::Publish(ModelManifest manifest, const SavedBasis* basis,
                                                                      const FileWriter& write_files) {
  MESHAE_RETURN_IF_ERROR(CheckModelName(manifest.name));
  if (manifest.kind.empty()) return absl::InvalidArgumentError("manifest kind is empty");
  // The JSON sections are checked before the lock is taken (WriteVersionContents parses them again to write).
  MESHAE_RETURN_IF_ERROR(ParseObjectSection(manifest.config_json, "manifest config").status());
  MESHAE_RETURN_IF_ERROR(ParseObjectSection(manifest.training_json, "manifest training").status());
  MESHAE_RETURN_IF_ERROR(ParseObjectSection(manifest.metrics_json, "manifest metrics").status());
  if (basis != nullptr) MESHAE_RETURN_IF_ERROR(CheckSavedBasis(*basis));
  if (manifest.created_utc.empty()) manifest.created_utc = UtcTimestamp();

  std::lock_guard<std::mutex> publish_lock(publish_mutex_);
  const std::string model_dir = JoinPath(root_, manifest.name);
  if (::mkdir(model_dir.c_str(), 0755) != 0 && errno != EEXIST) {
    return absl::InternalError(absl::StrCat("cannot create ", model_dir, ": ", std::strerror(errno)));
  }
  MESHAE_ASSIGN_OR_RETURN(PublishLock lock, PublishLock::Acquire(model_dir));
  RemoveStaleStaging(model_dir);

  MESHAE_ASSIGN_OR_RETURN(const std::vector<int64_t> existing, ListVersionDirectories(model_dir));
  int64_t version = ReadLastVersion(model_dir) + 1;
  for (int64_t v : existing) version = std::max(version, v + 1);
  if (version > kMaxVersion) return absl::OutOfRangeError(absl::StrCat("model ", manifest.name, " has run out of versions"));
  manifest.version = version;
  const std::string final_dir = JoinPath(model_dir, std::to_string(version));

  MESHAE_ASSIGN_OR_RETURN(const std::string staging,
                          MakeStagingDirectory(JoinPath(model_dir, absl::StrCat(".", version))));
  absl::StatusOr<std::shared_ptr<const StoredModel>> loaded = [&]() -> absl::StatusOr<std::shared_ptr<const StoredModel>> {
    MESHAE_RETURN_IF_ERROR(WriteVersionContents(staging, manifest, basis, write_files, options_.max_file_bytes));
    // Verify and load the staging directory exactly as Rescan will load the final one: a version that would be
    // refused never becomes visible.
    MESHAE_ASSIGN_OR_RETURN(std::shared_ptr<const StoredModel> model,
                            LoadDirectory(staging, manifest.name, manifest.version));
    // Recorded just before the version appears: a crash after the rename cannot hand the number out again, and a
    // publish that failed before this point has not used it up.
    MESHAE_RETURN_IF_ERROR(Annotate(WriteFileAtomically(JoinPath(model_dir, kLastVersionFile),
                                                        absl::StrCat(version)),
                                    "recording the version number"));
    absl::Status published = PublishDirectoryNoReplace(staging, final_dir);
    if (absl::IsAlreadyExists(published)) {
      return absl::FailedPreconditionError(absl::StrCat(
          final_dir, " appeared while publishing (another publisher not using the store's lock); nothing was published"));
    }
    MESHAE_RETURN_IF_ERROR(published);
    auto moved = std::make_shared<StoredModel>(*model);
    moved->directory = final_dir;
    return std::shared_ptr<const StoredModel>(std::move(moved));
  }();
  if (!loaded.ok()) {
    if (absl::Status s = RemoveDirectoryRecursively(staging); !s.ok()) {
      spdlog::warn("model store: cannot remove staging directory {}: {}", staging, std::string(s.message()));
    }
    return Annotate(loaded.status(), absl::StrCat("publishing ", manifest.name, " version ", version));
  }
  {
    std::lock_guard<std::mutex> maps_lock(mutex_);
    models_[manifest.name][version] = *loaded;
  }
  spdlog::info("model store {}: published {} version {}", root_, manifest.name, version);
  return loaded;
}

absl::StatusOr<std::shared_ptr<const StoredModel>> WriteModelDirectory(const std::string& dir, ModelManifest manifest,
                                                                        const SavedBasis* basis,
                                                                        const ModelStore::FileWriter& write_files,
                                                                        const ModelStoreOptions& options) {
  MESHAE_RETURN_IF_ERROR(CheckModelName(manifest.name));
  if (manifest.kind.empty()) return absl::InvalidArgumentError("manifest kind is empty");
  if (manifest.version < 1) return absl::InvalidArgumentError("manifest version must be >= 1");
  if (basis != nullptr) MESHAE_RETURN_IF_ERROR(CheckSavedBasis(*basis));
  if (manifest.created_utc.empty()) manifest.created_utc = UtcTimestamp();
  std::string target = dir;
  while (target.size() > 1 && target.back() == '/') target.pop_back();
  MESHAE_RETURN_IF_ERROR(CheckReplaceableModelDirectory(target));
  MESHAE_ASSIGN_OR_RETURN(const std::string staging, MakeStagingDirectory(target));
  absl::StatusOr<std::shared_ptr<const StoredModel>> loaded = [&]() -> absl::StatusOr<std::shared_ptr<const StoredModel>> {
    MESHAE_RETURN_IF_ERROR(WriteVersionContents(staging, manifest, basis, write_files, options.max_file_bytes));
    MESHAE_RETURN_IF_ERROR(LoadModelDirectory(staging, options).status());
    MESHAE_RETURN_IF_ERROR(PublishDirectory(staging, target));
    return LoadModelDirectory(target, options);
  }();
  if (!loaded.ok()) {
    (void)RemoveDirectoryRecursively(staging);
    return Annotate(loaded.status(), absl::StrCat("writing model directory ", target));
  }
  return loaded;
}

absl::Status CheckReplaceableModelDirectory(const std::string& dir) {
  std::error_code ec;
  const fs::file_status st = fs::symlink_status(dir, ec);
  if (!fs::exists(st)) return absl::OkStatus();
  if (!fs::is_directory(st)) {
    return absl::FailedPreconditionError(absl::StrCat(dir, " exists and is not a directory; refusing to replace it"));
  }
  if (fs::is_empty(dir, ec)) return absl::OkStatus();
  // Replace only a previous model directory: its manifest must say so (a saved basis or a user's directory that
  // happens to hold a manifest.json is not one).
  absl::StatusOr<std::string> text = ReadFileToString(JoinPath(dir, kManifestFile), int64_t{16} << 20);
  const Json j = text.ok() ? Json::parse(*text, nullptr, /*allow_exceptions=*/false) : Json();
  if (!text.ok() || !j.is_object() || j.value("format", Json()) != Json(kFormat)) {
    return absl::FailedPreconditionError(absl::StrCat(
        dir, " exists and is not a model directory (no meshae-model manifest.json); refusing to replace it"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::shared_ptr<const StoredModel>> LoadModelDirectory(const std::string& dir,
                                                                       const ModelStoreOptions& options) {
  std::map<std::string, ListedFile> files;
  MESHAE_ASSIGN_OR_RETURN(ModelManifest manifest, ReadAndVerifyModelDirectory(dir, options, &files));
  auto model = std::make_shared<StoredModel>();
  // A version without basis/ (a kind that needs none, such as a matcher) loads with a null basis; whether its kind
  // may lack one is for check_loaded (the kind's loader) to say. Every file is listed, so listing says presence.
  const bool has_basis = std::any_of(files.begin(), files.end(),
                                     [](const auto& entry) { return entry.first.rfind("basis/", 0) == 0; });
  if (has_basis) {
    absl::StatusOr<SavedBasis> basis = ReadSavedBasis(JoinPath(dir, "basis"), options.basis_read);
    if (!basis.ok()) return Annotate(basis.status(), absl::StrCat(dir, ": basis"));
    model->basis = std::make_shared<const SavedBasis>(std::move(*basis));
  }
  model->manifest = std::move(manifest);
  model->directory = dir;
  model->files = std::move(files);
  if (options.check_loaded) {
    if (absl::Status s = options.check_loaded(*model); !s.ok()) return Annotate(s, dir);
  }
  return std::shared_ptr<const StoredModel>(std::move(model));
}

}  // namespace meshae
