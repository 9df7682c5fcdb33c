// Early-return helpers for absl::Status / absl::StatusOr, the error convention of every fallible core API.
#pragma once

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"

#define MESHAE_CONCAT_INNER(a, b) a##b
#define MESHAE_CONCAT(a, b) MESHAE_CONCAT_INNER(a, b)

// Returns from the enclosing function when `expr` (an absl::Status) is not OK.
#define MESHAE_RETURN_IF_ERROR(expr)                 \
  do {                                               \
    ::absl::Status meshae_status_ = (expr);          \
    if (!meshae_status_.ok()) return meshae_status_; \
  } while (0)

// `MESHAE_ASSIGN_OR_RETURN(auto x, Compute());` binds the value or returns the error.
#define MESHAE_ASSIGN_OR_RETURN(lhs, expr) \
  MESHAE_ASSIGN_OR_RETURN_IMPL(MESHAE_CONCAT(meshae_statusor_, __LINE__), lhs, expr)
#define MESHAE_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                                 \
  if (!tmp.ok()) return std::move(tmp).status();     \
  lhs = std::move(tmp).value()

namespace meshae {

// The same status with "context: " before its message (the code is kept), so that an error deep in a pipeline
// names the shape or file it concerns.
inline absl::Status Annotate(const absl::Status& status, absl::string_view context) {
  if (status.ok()) return status;
  return absl::Status(status.code(), absl::StrCat(context, ": ", status.message()));
}

}  // namespace meshae
