// Shared output helpers for meshae-lab: errors go to stderr in one line and map to exit codes.
#pragma once

#include <iostream>
#include <string>

#include "absl/status/status.h"

namespace meshae::lab {

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;  // the command ran and failed (bad mesh, solver error, I/O)

inline int Fail(const absl::Status& status, const std::string& context = "") {
  std::cerr << "meshae-lab: " << (context.empty() ? "" : context + ": ") << status.message() << " ["
            << absl::StatusCodeToString(status.code()) << "]\n";
  return kExitFailure;
}

}  // namespace meshae::lab
