#include "tools/lab/match_settings.h"


namespace meshae::lab {

// Flags of the matching itself, identical for match and match-eval.
void AddAxiomaticMatchFlags(CLI::App* cmd, AxiomaticMatchOptions& options) {
  cmd->add_option("--k-fit", options.k_descriptor_fit, "size of the WKS functional map (ZoomOut's start)")
      ->check(CLI::Range(2, 1024));
  cmd->add_option("--k-end", options.zoomout.k_end, "ZoomOut's final size")->check(CLI::Range(2, 1024));
  cmd->add_option("--step", options.zoomout.step, "ZoomOut's size increment per iteration")
      ->check(CLI::Range(1, 1024));
  cmd->add_option("--mu", options.solve.mu, "weight of the Laplacian commutativity term of the fit")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--orientation-weight", options.orientation_weight,
                  "weight of the orientation-aware term (0: plain WKS, which can flip left and right)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--extra-orientation-weights", options.extra_orientation_weights,
                  "more orientation weights to fit; the best-scoring candidate is refined (none: only "
                  "--orientation-weight)")
      ->expected(0, 16)
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--zoomout-samples", options.zoomout_samples,
                  "farthest-point samples per shape for ZoomOut's iterations (0: exact, every vertex)")
      ->check(CLI::Range(0, 100000000));
}

// The settings a result was produced with, for the JSON reports (numbers are only comparable with these).
nlohmann::json MatchSettingsJson(const AxiomaticMatchOptions& options, const MeshOperatorOptions& ops) {
  return {{"k_fit", options.k_descriptor_fit},
          {"k_end", options.zoomout.k_end},
          {"step", options.zoomout.step},
          {"mu", options.solve.mu},
          {"orientation_weight", options.orientation_weight},
          {"extra_orientation_weights", options.extra_orientation_weights},
          {"zoomout_samples", options.zoomout_samples},
          {"k_eig", ops.k_eig}};
}

}  // namespace meshae::lab
