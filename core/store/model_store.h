// The model store (docs/design.md section 9): a directory of versioned models that the server serves.
//
//   <store>/<name>/<version>/         version: a positive decimal integer, "1", "2", ...
//       manifest.json                 {"format": "meshae-model", "format_version": 2, "name", "version", "kind",
//                                      "created_utc", "config": {...}, "training": {...}, "metrics": {...},
//                                      "files": [{"path", "bytes", "xxh3_128"}], "manifest_xxh3_128"}
//       basis/                        the SavedBasis (core/model/saved_basis.h) of the model; absent for a kind
//                                     that has none (a learned matcher)
//       ...                           kind-specific files (e.g. weights for an autoencoder), all listed in "files"
//
// Publishing writes a complete version into a staging directory next to the model's directory, fsyncs it and
// renames it into place (core/common/file_util.h), so a reader never sees a half-written version; a staging
// directory left by a crash (name starting with '.') is ignored and removed by the next publish of that model.
// Loading verifies the manifest (its own checksum "manifest_xxh3_128", over the manifest without that key), the size
// and checksum of every listed file and that no unlisted file is present, loads the basis, then runs the options'
// `check_loaded` (the server loads the version's codec there), so a version is loaded completely before it can
// become the newest. A version that fails is refused with a logged reason and never served, and the previous good
// version of that model keeps serving. Rescan() picks up new versions without a restart, and re-tries a refused
// version when anything in its directory changed (a copy into the store that was still landing).
// Format version 1 (written before the manifest checksum existed) is still read, without that checksum.
//
// Model names: 1-64 characters of [A-Za-z0-9_.-], not starting with '.' or '-' (they become directory names, so
// nothing that could leave the store is accepted).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/model/saved_basis.h"

namespace meshae {

// InvalidArgument naming the rule broken.
absl::Status CheckModelName(const std::string& name);

// The JSON sections of a manifest, kept as serialised JSON text so that this header needs no JSON library and
// each model kind owns its own config schema. Each must be a JSON object ("{}" when empty).
struct ModelManifest {
  std::string name;
  int64_t version = 0;
  std::string kind;          // the kind's manifest_kind (core/service/model_kinds.h): "linear", "autoencoder"
  std::string created_utc;   // ISO 8601
  std::string config_json = "{}";    // how the model was built (k1, k2, maps, detail, ...)
  std::string training_json = "{}";  // training data summary (dataset, split, shapes, categories, seconds)
  std::string metrics_json = "{}";   // measured quality (e.g. codec-eval figures)
};

// A file a manifest lists, as the manifest recorded it.
struct ListedFile {
  int64_t bytes = 0;
  std::string xxh3_128;
};

// One loaded, verified version.
struct StoredModel {
  ModelManifest manifest;
  std::string directory;                     // <store>/<name>/<version>
  std::shared_ptr<const SavedBasis> basis;  // loaded from basis/; null for a version without one (a matcher)
  std::map<std::string, ListedFile> files;  // relative path -> what manifest.json recorded for it
};

// The bytes of `relative_path` in `model`'s directory, checked against its manifest's size and checksum again at
// this read (a kind's loader reads its files through this, so a file changed after the version was verified is
// refused, DataLoss naming it, instead of served). NotFound when the manifest does not list the path.
absl::StatusOr<std::string> ReadListedModelFile(const StoredModel& model, const std::string& relative_path,
                                                int64_t max_bytes);

// A version that was refused, for operators (logs, GetModel).
struct RefusedVersion {
  std::string name;
  int64_t version = 0;
  std::string reason;
};

struct ModelStoreOptions {
  SavedBasisReadOptions basis_read;
  int64_t max_manifest_bytes = int64_t{16} << 20;
  int64_t max_file_bytes = int64_t{4} << 30;
  // Run on every version after its files and basis are verified and loaded, before it is listed (Rescan, Publish
  // before its rename, LoadModelDirectory): the rest of a complete load, by the kind's own loader, which this
  // library does not know. An error refuses the version with that reason. Unset: nothing more is checked.
  std::function<absl::Status(const StoredModel&)> check_loaded;
};

class ModelStore {
 public:
  // Creates `root` when missing (parent must exist: NotFound naming it). Does not load anything yet.
  static absl::StatusOr<std::unique_ptr<ModelStore>> Open(const std::string& root, ModelStoreOptions options = {});

  // Scans the store: loads every version not yet loaded, forgets versions whose directory disappeared, records
  // refused versions (with reasons, logged once each). Returns OK even when some versions are refused; an error
  // only when the store directory itself cannot be read. Thread-safe; readers keep the models they hold.
  absl::Status Rescan();

  // The newest loaded version of `name` (version 0), or that exact version. NotFound naming the model (and the
  // available versions when the version is missing).
  absl::StatusOr<std::shared_ptr<const StoredModel>> Get(const std::string& name, int64_t version = 0) const;

  // Newest version of every model, sorted by name.
  std::vector<std::shared_ptr<const StoredModel>> List() const;
  // Every loaded version of `name`, ascending (empty when unknown).
  std::vector<int64_t> Versions(const std::string& name) const;
  std::vector<RefusedVersion> Refused() const;

  // Writes a new version of `manifest.name` (its version is assigned: one above the highest existing directory
  // number) and loads it. `write_files(dir)` writes the kind-specific files into the staging directory `dir`;
  // the basis (null: none, for a kind that needs none) is written to dir/basis by this call; the manifest's file
  // list and checksums are computed here.
  // On any error nothing becomes visible. Returns the published, loaded version.
  using FileWriter = std::function<absl::Status(const std::string& staging_dir)>;
  absl::StatusOr<std::shared_ptr<const StoredModel>> Publish(ModelManifest manifest, const SavedBasis* basis,
                                                             const FileWriter& write_files = nullptr);
  absl::StatusOr<std::shared_ptr<const StoredModel>> Publish(ModelManifest manifest, const SavedBasis& basis,
                                                             const FileWriter& write_files = nullptr) {
    return Publish(std::move(manifest), &basis, write_files);
  }

  const std::string& root() const { return root_; }

 private:
  ModelStore(std::string root, ModelStoreOptions options);
  absl::StatusOr<std::shared_ptr<const StoredModel>> LoadVersion(const std::string& name, int64_t version) const;
  bool VersionDirectoryExists(const std::string& name, int64_t version) const;
  // Verifies and loads `dir` (a version directory, or a staging directory about to become one) as name/version.
  absl::StatusOr<std::shared_ptr<const StoredModel>> LoadDirectory(const std::string& dir, const std::string& name,
                                                                   int64_t version) const;

  const std::string root_;
  const ModelStoreOptions options_;
  mutable std::mutex mutex_;
  std::map<std::string, std::map<int64_t, std::shared_ptr<const StoredModel>>> models_;
  std::map<std::string, RefusedVersion> refused_;  // key "<name>/<version>"
  // Same keys: the version directory's state when refused; Rescan re-tries a refused version only when it changes.
  std::map<std::string, std::string> refused_fingerprints_;
  std::set<std::string> warned_names_;  // invalid model directory names already logged
  std::mutex publish_mutex_;                       // one publish at a time per store
};

// Reads and verifies <dir>/manifest.json and every file it lists (sizes, checksums, no unlisted files) without
// loading the basis. DataLoss naming the file for mismatches (the manifest's own checksum included);
// InvalidArgument for a malformed manifest. `files`, when given, receives the listed files.
absl::StatusOr<ModelManifest> ReadAndVerifyModelDirectory(const std::string& dir, const ModelStoreOptions& options,
                                                          std::map<std::string, ListedFile>* files = nullptr);

// The checksum a manifest carries as "manifest_xxh3_128": XXH3-128 (hex) of the compact JSON of the manifest
// object without that key. InvalidArgument when `manifest_json` is not a JSON object. For tools and tests that
// edit a manifest on purpose.
absl::StatusOr<std::string> ManifestChecksum(const std::string& manifest_json);

// A model version written outside a store (`meshae-lab train --out DIR`): the same files and checks as a store
// version, written atomically (staging sibling, fsync, rename); an existing DIR is replaced only when it is a
// previous model directory or empty (FailedPrecondition otherwise). To serve it, copy it to
// <store>/<manifest.name>/<manifest.version>/. Returns the directory loaded back and verified.
absl::StatusOr<std::shared_ptr<const StoredModel>> WriteModelDirectory(const std::string& dir, ModelManifest manifest,
                                                                        const SavedBasis* basis,
                                                                        const ModelStore::FileWriter& write_files,
                                                                        const ModelStoreOptions& options = {});
inline absl::StatusOr<std::shared_ptr<const StoredModel>> WriteModelDirectory(
    const std::string& dir, ModelManifest manifest, const SavedBasis& basis,
    const ModelStore::FileWriter& write_files = nullptr, const ModelStoreOptions& options = {}) {
  return WriteModelDirectory(dir, std::move(manifest), &basis, write_files, options);
}
// OK when `dir` may be (re)written by WriteModelDirectory: it does not exist, is empty, or is a model directory
// (its manifest.json has format "meshae-model"); FailedPrecondition naming it otherwise.
absl::Status CheckReplaceableModelDirectory(const std::string& dir);
// Verifies (ReadAndVerifyModelDirectory) and loads a model directory, wherever it is.
absl::StatusOr<std::shared_ptr<const StoredModel>> LoadModelDirectory(const std::string& dir,
                                                                       const ModelStoreOptions& options = {});

}  // namespace meshae
