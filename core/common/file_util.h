// Whole-file reads with a size cap, and atomic writes (temporary file in the same directory, fsync, rename), so
// that readers never observe a half-written file. The directory helpers do the same for a whole directory
// (a saved basis, a model version): build it complete in a staging sibling, then publish it with one rename.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace meshae {

// NotFound when the file does not exist, ResourceExhausted when it is larger than max_bytes.
absl::StatusOr<std::string> ReadFileToString(const std::string& path, int64_t max_bytes = int64_t{1} << 31);

absl::Status WriteFileAtomically(const std::string& path, std::string_view contents);

// Reads a file that a manifest lists with its size and XXH3-128 hex digest (ContentHash::Hex), and verifies it
// before anything parses it: DataLoss naming the file when it is missing, larger or smaller than listed, or its
// digest differs; ResourceExhausted when the listed size exceeds `max_bytes` (nothing is read then).
absl::StatusOr<std::string> ReadChecksummedFile(const std::string& path, int64_t listed_bytes,
                                                const std::string& listed_xxh3_128, int64_t max_bytes);

// Creates a new, empty, uniquely named sibling of `final_dir`, "<final_dir>.tmp-<pid>-<random>", to be filled
// and then handed to PublishDirectory. A sibling (not a system temp dir) so that the final rename stays on one
// file system and is atomic. NotFound naming the parent when final_dir's parent directory does not exist.
// `final_dir` itself need not exist. Trailing slashes are ignored.
absl::StatusOr<std::string> MakeStagingDirectory(const std::string& final_dir);

// Makes the complete directory `staging_dir` visible as `final_dir`: fsyncs every regular file under
// staging_dir (recursively) and every directory under it, then renames it onto final_dir and fsyncs the parent,
// so that after a crash final_dir is either the old contents or the whole new one, never a mix.
// staging_dir should be a sibling of final_dir (MakeStagingDirectory), since rename does not cross file systems.
// An existing final_dir is replaced: it is first renamed to a sibling "<final_dir>.old-<random>", the staging
// directory is renamed in, and the old one is then removed; if the second rename fails the old one is put back.
// Callers decide whether replacing is allowed; this function replaces whatever is there. Between the two
// renames final_dir briefly does not exist: readers must treat NotFound as "retry", not as corruption.
// On error, staging_dir is left for the caller to remove.
absl::Status PublishDirectory(const std::string& staging_dir, const std::string& final_dir);

// Like PublishDirectory, but never replaces anything: when final_dir already exists (another process published
// it first) the result is AlreadyExists and staging_dir is left for the caller to remove. Uses
// renameat2(RENAME_NOREPLACE), so the check and the rename are one atomic step; on file systems without it,
// falls back to an lstat check then rename(2), which still cannot replace a non-empty directory (ENOTEMPTY).
absl::Status PublishDirectoryNoReplace(const std::string& staging_dir, const std::string& final_dir);

// Removes `path` and everything under it (it does not follow symlinks out of the tree). OK when `path` does
// not exist, so cleanup code can call it unconditionally.
absl::Status RemoveDirectoryRecursively(const std::string& path);

}  // namespace meshae
