#include "tools/lab/basis_settings.h"

#include "core/common/status_macros.h"
#include "core/service/matcher_kind.h"
#include "core/store/model_store.h"

#include <algorithm>
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "tools/lab/match_settings.h"

namespace meshae::lab {

void AddBasisFlags(CLI::App* cmd, BasisFlags& flags) {
  cmd->add_option("--matcher", flags.matcher_dir,
                  "with --maps learned: the matcher model directory whose maps build the network");
  cmd->add_option("--maps", flags.maps,
                  "point maps of the network: gt (dataset ground truth; the default), axiomatic or learned "
                  "(--matcher)")
      ->check(CLI::IsMember({"gt", "axiomatic", "learned"}));
  cmd->add_option("--k1", flags.build.k1, "size of the network's functional maps")->check(CLI::Range(1, 1024));
  cmd->add_option("--k2", flags.build.k2, "size of the canonical latent basis (<= k1)")->check(CLI::Range(1, 1024));
  cmd->add_option("--split", flags.split, "split whose train shapes form the network");
  cmd->add_option("--threads", flags.build.threads, "eigensolver threads")->check(CLI::Range(1, 256));
  cmd->add_flag("!--joint-clb", flags.build.align_categories,
                "one joint CLB eigenproblem over all categories instead of per-category CLBs aligned through "
                "the template links");
  flags.build.match = RecommendedAxiomaticMatchOptions();
  AddAxiomaticMatchFlags(cmd, flags.build.match);
}

absl::Status LoadMatcherFlag(BasisFlags& flags, bool trains_without) {
  const bool learned = flags.maps == "learned";
  if (learned && flags.matcher_dir.empty()) {
    if (trains_without) return absl::OkStatus();
    return absl::InvalidArgumentError("--maps learned needs --matcher DIR");
  }
  if (!learned && !flags.matcher_dir.empty()) return absl::InvalidArgumentError("--matcher applies to --maps learned");
  if (!learned) return absl::OkStatus();
  absl::StatusOr<std::shared_ptr<const StoredModel>> stored = LoadModelDirectory(flags.matcher_dir);
  if (!stored.ok()) return Annotate(stored.status(), flags.matcher_dir);
  absl::StatusOr<std::shared_ptr<const LearnedMatcher>> matcher = LoadMatcherKind(**stored);
  if (!matcher.ok()) return matcher.status();
  flags.build.matcher = *std::move(matcher);
  return absl::OkStatus();
}

absl::Status ApplyBasisFlags(BasisFlags& flags) {
  absl::StatusOr<PointMapSource> maps = ParsePointMapSource(flags.maps.empty() ? "gt" : flags.maps);
  if (!maps.ok()) return maps.status();
  flags.build.maps = *maps;
  MESHAE_RETURN_IF_ERROR(LoadMatcherFlag(flags));
  if (flags.build.k2 > flags.build.k1) {
    return absl::InvalidArgumentError(
        absl::StrCat("--k2 ", flags.build.k2, " is larger than --k1 ", flags.build.k1));
  }
  return absl::OkStatus();
}

BasisBuildProgressCallback StderrProgress() {
  return [](const BasisBuildProgress& p) {
    const int64_t every = std::max<int64_t>(1, p.total / 20);
    if (p.step == 1 || p.step == p.total || p.step % every == 0) {
      std::fprintf(stderr, "[%s %lld/%lld] %s\n", p.stage.c_str(), static_cast<long long>(p.step),
                   static_cast<long long>(p.total), p.item.c_str());
    }
    return absl::OkStatus();
  };
}

nlohmann::json BasisReportJson(const BasisBuildReport& report, const SavedBasis& basis) {
  nlohmann::json templates = nlohmann::json::array();
  for (const BasisTemplate& t : basis.templates) {
    templates.push_back({{"category", t.category}, {"shape", t.shape_name}, {"vertices", t.mesh.num_vertices()}});
  }
  return {{"shapes", report.shape_names.size()},
          {"edges", report.edges},
          {"ground_truth_edges", report.ground_truth_edges},
          {"axiomatic_edges", report.axiomatic_edges},
          {"added_templates", report.added_templates},
          {"templates", templates},
          {"k1", basis.config.k1},
          {"k2", basis.config.k2},
          {"maps", basis.config.maps},
          {"consistency_error", report.consistency_error},
          {"clb_constraint_error", report.clb_constraint_error},
          {"dense_solve", report.dense_solve},
          {"clb", report.category_aligned ? "category-aligned" : "joint"},
          {"seconds",
           {{"read", report.seconds.read},
            {"operators", report.seconds.operators},
            {"maps", report.seconds.maps},
            {"basis", report.seconds.basis},
            {"total", report.seconds.total}}}};
}

}  // namespace meshae::lab
