// ListBatchInputs and StatusCodeName (client/meshae_client.h).
#include <algorithm>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "client/meshae_client.h"
#include "core/common/file_util.h"
#include "core/common/status_macros.h"
#include "core/mesh/mesh_io.h"

namespace meshae::client {

absl::StatusOr<std::vector<std::string>> ListBatchInputs(const std::string& dir_or_list) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(dir_or_list, ec);
  if (ec || !fs::exists(st)) return absl::NotFoundError(absl::StrCat(dir_or_list, ": no such file or directory"));
  std::vector<std::string> paths;
  if (fs::is_directory(st)) {
    for (fs::directory_iterator it(dir_or_list, ec), end; !ec && it != end; it.increment(ec)) {
      std::error_code fec;
      if (!it->is_regular_file(fec)) continue;
      if (!MeshFormatFromPath(it->path().string()).ok()) continue;  // not a mesh file
      paths.push_back(it->path().string());
    }
    if (ec) return absl::InternalError(absl::StrCat(dir_or_list, ": cannot list: ", ec.message()));
    std::sort(paths.begin(), paths.end());
    if (paths.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(dir_or_list, ": no mesh files (",
                                                     absl::StrJoin(SupportedMeshExtensions(), " "), ") in it"));
    }
    return paths;
  }
  MESHAE_ASSIGN_OR_RETURN(std::string text, ReadFileToString(dir_or_list, int64_t{256} << 20));
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    line = absl::StripAsciiWhitespace(line);
    if (line.empty() || line.front() == '#') continue;
    paths.emplace_back(line);
  }
  if (paths.empty()) return absl::InvalidArgumentError(absl::StrCat(dir_or_list, ": lists no mesh paths"));
  return paths;
}

std::string StatusCodeName(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kOk: return "OK";
    case absl::StatusCode::kCancelled: return "CANCELLED";
    case absl::StatusCode::kUnknown: return "UNKNOWN";
    case absl::StatusCode::kInvalidArgument: return "INVALID_ARGUMENT";
    case absl::StatusCode::kDeadlineExceeded: return "DEADLINE_EXCEEDED";
    case absl::StatusCode::kNotFound: return "NOT_FOUND";
    case absl::StatusCode::kAlreadyExists: return "ALREADY_EXISTS";
    case absl::StatusCode::kPermissionDenied: return "PERMISSION_DENIED";
    case absl::StatusCode::kResourceExhausted: return "RESOURCE_EXHAUSTED";
    case absl::StatusCode::kFailedPrecondition: return "FAILED_PRECONDITION";
    case absl::StatusCode::kAborted: return "ABORTED";
    case absl::StatusCode::kOutOfRange: return "OUT_OF_RANGE";
    case absl::StatusCode::kUnimplemented: return "UNIMPLEMENTED";
    case absl::StatusCode::kInternal: return "INTERNAL";
    case absl::StatusCode::kUnavailable: return "UNAVAILABLE";
    case absl::StatusCode::kDataLoss: return "DATA_LOSS";
    case absl::StatusCode::kUnauthenticated: return "UNAUTHENTICATED";
    default: return absl::StrCat("CODE_", static_cast<int>(code));
  }
}

}  // namespace meshae::client
