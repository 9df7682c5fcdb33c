// Settings shared by `meshae-lab match` and `match-eval`: the matching flags, the operators matching needs, and
// the settings block of the JSON reports.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/fmap/axiomatic_matching.h"
#include "core/spectral/mesh_operators.h"

namespace meshae::lab {

// The command-line defaults: orientation-aware fit (plain WKS flips left and right on humans) and ZoomOut on 500
// farthest-point samples per shape (exact ZoomOut costs ~10x more for a small gain; docs/benchmarks.md).
AxiomaticMatchOptions LabMatchDefaults();

void AddAxiomaticMatchFlags(CLI::App* cmd, AxiomaticMatchOptions& options);
MeshOperatorOptions OperatorOptionsForMatching(const AxiomaticMatchOptions& options, int threads);
nlohmann::json MatchSettingsJson(const AxiomaticMatchOptions& options, const MeshOperatorOptions& ops);

}  // namespace meshae::lab
