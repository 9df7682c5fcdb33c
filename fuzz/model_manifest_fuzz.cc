// Fuzz target: model manifests (core/store/model_store.h, ReadAndVerifyModelDirectory, which the store runs on every
// version before it loads one). The input is written as manifest.json into a directory of this process's own (under
// /dev/shm, else $TMPDIR; removed at exit) and the directory is verified; the basis is not loaded. Built twice: with
// MESHAE_FUZZ_LISTED_FILES the directory also holds the two small files of fuzz/fuzz_fixtures.h (one in a
// subdirectory), so that the listing, size and checksum checks see files to compare; without, manifest.json alone.
// An accepted manifest must also satisfy what a loaded version relies on: a valid model name, a positive version, a
// kind, and config, training and metrics that are JSON objects.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/store/model_store.h"
#include "fuzz/fuzz_check.h"
#include "fuzz/fuzz_fixtures.h"

namespace {

using meshae::fuzz::FuzzCheck;
using meshae::fuzz::FuzzFail;

std::string* model_dir = nullptr;

void WriteFileOrDie(const std::string& path, std::string_view bytes) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) FuzzFail(absl::StrCat("cannot create ", path));
  const bool written = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  if (std::fclose(f) != 0 || !written) FuzzFail(absl::StrCat("cannot write ", path));
}

void RemoveModelDir() {
  std::error_code ignored;
  std::filesystem::remove_all(*model_dir, ignored);
}

// Every input is a file write and a directory scan: on a disk-backed /tmp that is 50 times slower than in memory
// (fuzz/README.md), so /dev/shm comes first when it is there. MESHAE_FUZZ_TMPDIR overrides.
std::string ScratchParent() {
  if (const char* dir = std::getenv("MESHAE_FUZZ_TMPDIR"); dir != nullptr && *dir != '\0') return dir;
  if (::access("/dev/shm", W_OK | X_OK) == 0) return "/dev/shm";
  const char* tmp = std::getenv("TMPDIR");
  return tmp != nullptr && *tmp != '\0' ? tmp : "/tmp";
}

bool IsObjectText(const std::string& text) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  return !j.is_discarded() && j.is_object();
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  meshae::fuzz::QuietLogs();
  std::string pattern = absl::StrCat(ScratchParent(), "/meshae-manifest-fuzz-XXXXXX");
  if (::mkdtemp(pattern.data()) == nullptr) FuzzFail(absl::StrCat("cannot create ", pattern));
  model_dir = new std::string(pattern);
  std::atexit(RemoveModelDir);
#ifdef MESHAE_FUZZ_LISTED_FILES
  std::filesystem::create_directory(*model_dir + "/basis");
  WriteFileOrDie(absl::StrCat(*model_dir, "/", meshae::fuzz::kListedWeightsPath), meshae::fuzz::kListedWeights);
  WriteFileOrDie(absl::StrCat(*model_dir, "/", meshae::fuzz::kListedBasisPath), meshae::fuzz::kListedBasis);
#endif
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  WriteFileOrDie(*model_dir + "/manifest.json", meshae::fuzz::AsBytes(data, size));
  const absl::StatusOr<meshae::ModelManifest> manifest =
      meshae::ReadAndVerifyModelDirectory(*model_dir, meshae::ModelStoreOptions{});
  if (!manifest.ok()) return 0;
  FuzzCheck(meshae::CheckModelName(manifest->name).ok(), "an accepted manifest has an invalid model name");
  FuzzCheck(manifest->version > 0, "an accepted manifest has a version below 1");
  FuzzCheck(!manifest->kind.empty(), "an accepted manifest has an empty kind");
  FuzzCheck(IsObjectText(manifest->config_json) && IsObjectText(manifest->training_json) &&
                IsObjectText(manifest->metrics_json),
            "an accepted manifest has a config, training or metrics section that is not a JSON object");
  return 0;
}
