// Settings shared by `meshae-lab match`, `match-eval` and the basis commands: the matching flags and
// the settings block of the JSON reports. Defaults and operator options come from core/fmap/axiomatic_matching.h.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/fmap/axiomatic_matching.h"
#include "core/spectral/mesh_operators.h"

namespace meshae::lab {

void AddAxiomaticMatchFlags(CLI::App* cmd, AxiomaticMatchOptions& options);
nlohmann::json MatchSettingsJson(const AxiomaticMatchOptions& options, const MeshOperatorOptions& ops);

}  // namespace meshae::lab
