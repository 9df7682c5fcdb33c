// A bound on the nesting of JSON text read from outside (manifests, operation records), checked before it is parsed:
// nlohmann::json parses, dumps and destroys values recursively, so text nested ~100,000 levels deep (a few hundred KB,
// well under any size cap) overflows the stack (found by fuzz/model_manifest_fuzz).
#pragma once

#include <string_view>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace meshae {

// InvalidArgument naming `what` when an object or array in `text` nests deeper than `max_depth` (outside strings).
inline absl::Status CheckJsonDepth(std::string_view text, const char* what, int max_depth = 64) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '{' || c == '[') {
      if (++depth > max_depth) {
        return absl::InvalidArgumentError(absl::StrCat(what, " nests deeper than ", max_depth, " levels"));
      }
    } else if (c == '}' || c == ']') {
      --depth;
    }
  }
  return absl::OkStatus();
}

}  // namespace meshae
