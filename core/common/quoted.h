// Untrusted text (a client's id, name or category) inside an error message or a log line: quoted, at most
// `max_bytes` of it with the rest counted, every byte outside printable ASCII written as \xNN. A 1 MiB id then
// makes a short message, and a newline in a name cannot forge a log line.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

#include "absl/strings/str_format.h"

namespace meshae {

inline std::string Quoted(std::string_view text, size_t max_bytes = 64, char quote = '"') {
  std::string out(1, quote);
  const size_t shown = text.size() < max_bytes ? text.size() : max_bytes;
  for (size_t i = 0; i < shown; ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c == static_cast<unsigned char>(quote) || c == '\\') {
      out += '\\';
      out += static_cast<char>(c);
    } else if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      out += absl::StrFormat("\\x%02x", c);
    }
  }
  out += quote;
  if (shown < text.size()) out += absl::StrFormat(" (+%d more bytes)", text.size() - shown);
  return out;
}

}  // namespace meshae
