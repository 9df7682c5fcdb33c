// Where this server process writes uploaded training data: its own directory under <store>/.uploads, held with an
// flock on its owner file for the life of the process. Several replicas share one store volume (deploy/), so a
// starting server removes only the areas whose owner is gone (their lock can be taken), never the uploads of a
// replica that is still running. Entries of servers from before areas existed (upload-* directly under .uploads,
// no owner) are left to age: removed only once older than `legacy_max_age`.
#pragma once

#include <chrono>
#include <memory>
#include <string>

#include "absl/status/statusor.h"

namespace meshae::server {

class UploadArea {
 public:
  // Creates <uploads_root>/<host>-<pid>-<random>/ and locks it, after removing the areas of dead owners.
  static absl::StatusOr<std::unique_ptr<UploadArea>> Open(
      const std::string& uploads_root, std::chrono::hours legacy_max_age = std::chrono::hours(24 * 7));
  ~UploadArea();  // removes this area (what a running job still reads is gone with the process anyway)
  UploadArea(const UploadArea&) = delete;
  UploadArea& operator=(const UploadArea&) = delete;

  const std::string& directory() const { return directory_; }

 private:
  UploadArea(std::string directory, int lock_fd) : directory_(std::move(directory)), lock_fd_(lock_fd) {}
  std::string directory_;
  int lock_fd_;
};

// The owner file inside an area; an area whose owner file cannot be flock'ed belongs to a live process.
inline constexpr char kUploadOwnerFile[] = ".owner.lock";

}  // namespace meshae::server
