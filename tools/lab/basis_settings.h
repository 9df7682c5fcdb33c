// Settings shared by `meshae-lab fmn` and `codec-eval`: the flags that choose how a latent basis is built, its
// progress lines on stderr, and the basis block of the JSON reports.
#pragma once

#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/model/basis_builder.h"

namespace meshae::lab {

// Flags bound to `options` and to `maps` (the --maps value, parsed by ApplyBasisFlags).
struct BasisFlags {
  BasisBuildOptions build;
  std::string maps;   // empty: gt (or, with a saved basis, how that basis was made)
  std::string split;  // empty: the command's default
  std::string matcher_dir;  // --maps learned: a matcher model directory (meshae-lab train --model matcher)
};
void AddBasisFlags(CLI::App* cmd, BasisFlags& flags);
// Parses --maps into flags.build.maps (and loads --matcher for learned maps).
absl::Status ApplyBasisFlags(BasisFlags& flags);
// Loads --matcher into flags.build.matcher when it is given; InvalidArgument for --maps learned without it or
// --matcher without --maps learned; the directory's and the matcher's errors otherwise.
// `trains_without`: --maps learned without --matcher is fine (meshae-lab train then trains the matcher first).
absl::Status LoadMatcherFlag(BasisFlags& flags, bool trains_without = false);

// Prints "[stage step/total] item" to stderr about twenty times per stage (and every step of short stages).
BasisBuildProgressCallback StderrProgress();

nlohmann::json BasisReportJson(const BasisBuildReport& report, const SavedBasis& basis);

}  // namespace meshae::lab
