#include "core/common/file_util.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <random>
#include <system_error>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/content_hash.h"
#include "spdlog/spdlog.h"

namespace meshae {
namespace {

absl::Status ErrnoStatus(const std::string& what, const std::string& path) {
  const int err = errno;
  const std::string message = absl::StrCat(what, " ", path, ": ", std::strerror(err));
  if (err == ENOENT) return absl::NotFoundError(message);
  if (err == EACCES || err == EPERM) return absl::PermissionDeniedError(message);
  return absl::InternalError(message);
}

absl::Status FilesystemStatus(const std::string& what, const std::string& path, const std::error_code& ec) {
  const std::string message = absl::StrCat(what, " ", path, ": ", ec.message());
  if (ec == std::errc::no_such_file_or_directory) return absl::NotFoundError(message);
  if (ec == std::errc::permission_denied || ec == std::errc::operation_not_permitted) {
    return absl::PermissionDeniedError(message);
  }
  return absl::InternalError(message);
}

// "a/b/" and "a/b" name the same directory, but appending a suffix must go to "b", not inside it.
std::string WithoutTrailingSlashes(const std::string& path) {
  std::string p = path;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  return p;
}

std::string ParentOf(const std::string& path) {
  const std::string parent = std::filesystem::path(path).parent_path().string();
  return parent.empty() ? "." : parent;
}

std::string RandomSuffix() {
  std::random_device rd;
  return absl::StrFormat("%08x%08x", rd(), rd());
}

// Flushes a file's data, or a directory's entries, to stable storage.
absl::Status FsyncPath(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), (directory ? O_RDONLY | O_DIRECTORY : O_RDONLY) | O_CLOEXEC);
  if (fd < 0) return ErrnoStatus("cannot open", path);
  if (::fsync(fd) != 0) {
    absl::Status s = ErrnoStatus("cannot fsync", path);
    ::close(fd);
    return s;
  }
  ::close(fd);
  return absl::OkStatus();
}

// Every regular file and directory under `dir`, children before their directory, so that a directory's fsync
// comes after its entries' contents are durable.
absl::Status FsyncTree(const std::string& dir) {
  std::error_code ec;
  std::vector<std::string> dirs;
  for (auto it = std::filesystem::recursive_directory_iterator(dir, ec);
       !ec && it != std::filesystem::recursive_directory_iterator(); it.increment(ec)) {
    const auto status = it->symlink_status(ec);
    if (ec) break;
    if (std::filesystem::is_regular_file(status)) {
      if (absl::Status s = FsyncPath(it->path().string(), false); !s.ok()) return s;
    } else if (std::filesystem::is_directory(status)) {
      dirs.push_back(it->path().string());
    }
  }
  if (ec) return FilesystemStatus("cannot list", dir, ec);
  for (auto d = dirs.rbegin(); d != dirs.rend(); ++d) {
    if (absl::Status s = FsyncPath(*d, true); !s.ok()) return s;
  }
  return FsyncPath(dir, true);
}

}  // namespace

absl::StatusOr<std::string> ReadFileToString(const std::string& path, int64_t max_bytes) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return ErrnoStatus("cannot open", path);
  struct stat st;
  if (::fstat(fd, &st) != 0) {
    ::close(fd);
    return ErrnoStatus("cannot stat", path);
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    return absl::InvalidArgumentError(absl::StrCat(path, " is not a regular file"));
  }
  if (st.st_size > max_bytes) {
    ::close(fd);
    return absl::ResourceExhaustedError(
        absl::StrFormat("%s is %d bytes, over the limit of %d bytes", path, st.st_size, max_bytes));
  }
  std::string contents(static_cast<size_t>(st.st_size), '\0');
  size_t done = 0;
  while (done < contents.size()) {
    const ssize_t n = ::read(fd, contents.data() + done, contents.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      ::close(fd);
      return ErrnoStatus("cannot read", path);
    }
    if (n == 0) break;  // the file shrank while reading
    done += static_cast<size_t>(n);
  }
  ::close(fd);
  contents.resize(done);
  return contents;
}

absl::Status WriteFileAtomically(const std::string& path, std::string_view contents) {
  std::random_device rd;
  const std::string temp = absl::StrFormat("%s.tmp-%d-%08x", path, ::getpid(), rd());
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return ErrnoStatus("cannot create", temp);
  size_t done = 0;
  while (done < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + done, contents.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      absl::Status s = ErrnoStatus("cannot write", temp);
      ::close(fd);
      ::unlink(temp.c_str());
      return s;
    }
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    absl::Status s = ErrnoStatus("cannot flush", temp);
    ::unlink(temp.c_str());
    return s;
  }
  if (::rename(temp.c_str(), path.c_str()) != 0) {
    absl::Status s = ErrnoStatus("cannot rename into", path);
    ::unlink(temp.c_str());
    return s;
  }
  return absl::OkStatus();
}

absl::StatusOr<std::string> MakeStagingDirectory(const std::string& final_dir) {
  const std::string target = WithoutTrailingSlashes(final_dir);
  const std::string parent = ParentOf(target);
  struct stat st;
  if (::stat(parent.c_str(), &st) != 0) return ErrnoStatus("parent directory does not exist:", parent);
  if (!S_ISDIR(st.st_mode)) return absl::NotFoundError(absl::StrCat("parent ", parent, " is not a directory"));
  // A collision needs the same pid and 64 random bits; retry a few times rather than reason about it.
  for (int attempt = 0; attempt < 8; ++attempt) {
    const std::string staging = absl::StrFormat("%s.tmp-%d-%s", target, ::getpid(), RandomSuffix());
    if (::mkdir(staging.c_str(), 0755) == 0) return staging;
    if (errno != EEXIST) return ErrnoStatus("cannot create", staging);
  }
  return absl::InternalError(absl::StrCat("cannot find a free staging name next to ", target));
}

absl::Status PublishDirectory(const std::string& staging_dir, const std::string& final_dir) {
  const std::string staging = WithoutTrailingSlashes(staging_dir);
  const std::string target = WithoutTrailingSlashes(final_dir);
  if (absl::Status s = FsyncTree(staging); !s.ok()) return s;
  const std::string parent = ParentOf(target);

  struct stat st;
  const bool replacing = ::lstat(target.c_str(), &st) == 0;
  std::string old;
  if (replacing) {
    old = absl::StrFormat("%s.old-%s", target, RandomSuffix());
    if (::rename(target.c_str(), old.c_str()) != 0) return ErrnoStatus("cannot move aside", target);
  }
  if (::rename(staging.c_str(), target.c_str()) != 0) {
    absl::Status s = ErrnoStatus(absl::StrCat("cannot rename ", staging, " to"), target);
    if (replacing && ::rename(old.c_str(), target.c_str()) != 0) {
      return absl::DataLossError(absl::StrCat(s.message(), "; and the previous contents could not be put back from ",
                                              old, ": ", std::strerror(errno)));
    }
    return s;
  }
  if (absl::Status s = FsyncPath(parent, true); !s.ok()) return s;
  if (replacing) {
    // The new directory is durable; a leftover old one only wastes space, so it does not fail the publish.
    if (absl::Status s = RemoveDirectoryRecursively(old); !s.ok()) {
      spdlog::warn("published {} but could not remove the previous version {}: {}", target, old, std::string(s.message()));
    }
  }
  return absl::OkStatus();
}

absl::Status PublishDirectoryNoReplace(const std::string& staging_dir, const std::string& final_dir) {
  const std::string staging = WithoutTrailingSlashes(staging_dir);
  const std::string target = WithoutTrailingSlashes(final_dir);
  if (absl::Status s = FsyncTree(staging); !s.ok()) return s;
  const auto exists_error = [&] { return absl::AlreadyExistsError(absl::StrCat(target, " already exists")); };
  int rc = ::renameat2(AT_FDCWD, staging.c_str(), AT_FDCWD, target.c_str(), RENAME_NOREPLACE);
  if (rc != 0 && (errno == EINVAL || errno == ENOSYS || errno == ENOTSUP)) {
    struct stat st;
    if (::lstat(target.c_str(), &st) == 0) return exists_error();
    rc = ::rename(staging.c_str(), target.c_str());
  }
  if (rc != 0) {
    if (errno == EEXIST || errno == ENOTEMPTY) return exists_error();
    return ErrnoStatus(absl::StrCat("cannot rename ", staging, " to"), target);
  }
  return FsyncPath(ParentOf(target), true);
}

absl::Status RemoveDirectoryRecursively(const std::string& path) {
  std::error_code ec;
  std::filesystem::remove_all(path, ec);
  if (ec && ec != std::errc::no_such_file_or_directory) return FilesystemStatus("cannot remove", path, ec);
  return absl::OkStatus();
}

absl::StatusOr<std::string> ReadChecksummedFile(const std::string& path, int64_t listed_bytes,
                                                const std::string& listed_xxh3_128, int64_t max_bytes) {
  if (listed_bytes > max_bytes) {
    return absl::ResourceExhaustedError(absl::StrFormat("%s is listed as %d bytes, over the limit of %d bytes", path,
                                                        listed_bytes, max_bytes));
  }
  // Read no more than the listed size: a grown file is refused without reading all of it.
  absl::StatusOr<std::string> bytes = ReadFileToString(path, listed_bytes);
  if (!bytes.ok()) {
    if (absl::IsNotFound(bytes.status())) {
      return absl::DataLossError(absl::StrCat(path, " is listed in manifest.json but missing"));
    }
    if (absl::IsResourceExhausted(bytes.status())) {
      return absl::DataLossError(absl::StrCat(path, " is larger than the ", listed_bytes, " bytes manifest.json says"));
    }
    return absl::Status(bytes.status().code(), absl::StrCat(path, ": ", bytes.status().message()));
  }
  if (static_cast<int64_t>(bytes->size()) != listed_bytes) {
    return absl::DataLossError(absl::StrFormat("%s is %d bytes, manifest.json says %d (truncated or replaced)", path,
                                               bytes->size(), listed_bytes));
  }
  const std::string hex = HashBytes(bytes->data(), bytes->size()).Hex();
  if (hex != listed_xxh3_128) {
    return absl::DataLossError(absl::StrCat(path, " has checksum ", hex, ", manifest.json says ", listed_xxh3_128));
  }
  return bytes;
}

}  // namespace meshae
