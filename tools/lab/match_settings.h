// Settings shared by `meshae-lab match` and `match-eval`: the matching flags, the operators matching needs, and
// the settings block of the JSON reports.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/fmap/axiomatic_matching.h"
#include "core/spectral/mesh_operators.h"

namespace meshae::lab {

// The command-line defaults: RecommendedAxiomaticMatchOptions() (orientation-aware fit, ZoomOut on 500
// farthest-point samples per shape).
AxiomaticMatchOptions LabMatchDefaults();

void AddAxiomaticMatchFlags(CLI::App* cmd, AxiomaticMatchOptions& options);
MeshOperatorOptions OperatorOptionsForMatching(const AxiomaticMatchOptions& options, int threads);
nlohmann::json MatchSettingsJson(const AxiomaticMatchOptions& options, const MeshOperatorOptions& ops);

}  // namespace meshae::lab
