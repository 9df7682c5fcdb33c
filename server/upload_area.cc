#include "server/upload_area.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <random>
#include <system_error>

#include <spdlog/spdlog.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/file_util.h"

namespace meshae::server {
namespace {

namespace fs = std::filesystem;

// An open, exclusively flock'ed owner file, or -1 when another process holds it (or it cannot be opened).
int TryLockOwner(const fs::path& owner, bool create) {
  const int fd = ::open(owner.c_str(), O_RDWR | O_CLOEXEC | (create ? O_CREAT : 0), 0644);
  if (fd < 0) return -1;
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// Removes the areas no live process owns, and legacy upload directories older than `legacy_max_age`.
void RemoveAbandoned(const fs::path& root, std::chrono::hours legacy_max_age) {
  std::error_code ec;
  for (const fs::directory_entry& entry : fs::directory_iterator(root, ec)) {
    if (!entry.is_directory(ec)) continue;
    const fs::path owner = entry.path() / kUploadOwnerFile;
    bool remove = false;
    if (fs::exists(owner, ec)) {
      const int fd = TryLockOwner(owner, /*create=*/false);
      remove = fd >= 0;  // its owner is gone: the lock went with its process
      if (fd >= 0) ::close(fd);
    } else {
      const auto age = fs::file_time_type::clock::now() - fs::last_write_time(entry.path(), ec);
      remove = !ec && age > legacy_max_age;
    }
    if (!remove) continue;
    if (absl::Status s = RemoveDirectoryRecursively(entry.path().string()); !s.ok()) {
      spdlog::warn("uploads: cannot remove abandoned {}: {}", entry.path().string(), std::string(s.message()));
    } else {
      spdlog::info("uploads: removed abandoned {}", entry.path().string());
    }
  }
}

}  // namespace

absl::StatusOr<std::unique_ptr<UploadArea>> UploadArea::Open(const std::string& uploads_root,
                                                             std::chrono::hours legacy_max_age) {
  std::error_code ec;
  fs::create_directories(uploads_root, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", uploads_root, ": ", ec.message()));
  RemoveAbandoned(uploads_root, legacy_max_age);
  char host[256] = "host";
  ::gethostname(host, sizeof(host) - 1);
  std::random_device rd;
  const fs::path dir = fs::path(uploads_root) / absl::StrFormat("%s-%d-%08x", host, ::getpid(), rd());
  fs::create_directory(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", dir.string(), ": ", ec.message()));
  const int fd = TryLockOwner(dir / kUploadOwnerFile, /*create=*/true);
  if (fd < 0) {
    return absl::InternalError(absl::StrCat("cannot lock ", (dir / kUploadOwnerFile).string(), ": ",
                                            std::strerror(errno)));
  }
  return std::unique_ptr<UploadArea>(new UploadArea(dir.string(), fd));
}

UploadArea::~UploadArea() {
  (void)RemoveDirectoryRecursively(directory_);
  ::close(lock_fd_);
}

}  // namespace meshae::server
