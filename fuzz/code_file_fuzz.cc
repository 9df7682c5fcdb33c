// Fuzz target: latent code files, CODE.json (client/code_file.cc, CodeFileFromJson: what ReadCodeFile parses once it
// has read the file). A code the reader accepts must also be one the writer writes (CodeFileToJson), and the text
// written must read back as the same code.
#include <cstddef>
#include <cstdint>
#include <string>

#include "absl/strings/str_cat.h"
#include "client/meshae_client.h"
#include "fuzz/fuzz_check.h"

namespace {

using meshae::client::CodeFile;

bool SameCodeFile(const CodeFile& a, const CodeFile& b) {
  if (a.code.model != b.code.model || a.code.model_version != b.code.model_version || a.code.rows != b.code.rows ||
      a.code.cols != b.code.cols || a.code.values.size() != b.code.values.size() ||
      a.template_category != b.template_category || a.normalization.has_value() != b.normalization.has_value()) {
    return false;
  }
  // == rather than bits: a value of -0 is written "-0", which JSON reads as the integer 0, so it comes back as +0;
  // harmless in a latent code, and not what this target looks for.
  if (a.code.values != b.code.values) return false;
  if (a.normalization) {
    const auto &n = *a.normalization, &m = *b.normalization;
    if (n.center[0] != m.center[0] || n.center[1] != m.center[1] || n.center[2] != m.center[2] || n.scale != m.scale) {
      return false;
    }
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using meshae::fuzz::FuzzCheck;
  const std::string text_in(meshae::fuzz::AsBytes(data, size));
  const absl::StatusOr<CodeFile> file = meshae::client::CodeFileFromJson(text_in);
  if (!file.ok()) return 0;
  const absl::StatusOr<std::string> text = meshae::client::CodeFileToJson(*file);
  FuzzCheck(text.ok(), absl::StrCat("an accepted code file cannot be written: ", text.status().ToString()));
  const absl::StatusOr<CodeFile> again = meshae::client::CodeFileFromJson(*text);
  FuzzCheck(again.ok(), absl::StrCat("a written code file does not read back: ", again.status().ToString()));
  FuzzCheck(SameCodeFile(*file, *again), "a code file read back differs from the one written");
  return 0;
}
