// meshae models [--json]: the served models (ListModels), as a table (kind, latent shape, arithmetic, templates,
// metrics) or as JSON.
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "client/cli/cli_common.h"

namespace meshae::cli {

using client::Client;
using client::ModelInfoData;
using client::TemplateInfoData;

namespace {

nlohmann::json EmbeddedJson(const std::string& text) {
  if (text.empty()) return nullptr;
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  return j.is_discarded() ? nlohmann::json(text) : j;
}

nlohmann::json ModelJson(const ModelInfoData& m) {
  nlohmann::json templates = nlohmann::json::array();
  for (const TemplateInfoData& t : m.templates) {
    templates.push_back({{"category", t.category}, {"shape_name", t.shape_name}, {"vertices", t.vertices},
                         {"faces", t.faces}});
  }
  return {{"name", m.name},
          {"version", m.version},
          {"versions", m.versions},
          {"kind", m.kind},
          {"latent_rows", m.latent_rows},
          {"latent_cols", m.latent_cols},
          {"templates", templates},
          {"config", EmbeddedJson(m.config_json)},
          {"training", EmbeddedJson(m.training_json)},
          {"metrics", EmbeddedJson(m.metrics_json)},
          {"created_utc", m.created_utc},
          {"arithmetic", m.arithmetic}};
}

// "key=value ..." of the metrics' numbers, for the table.
std::string MetricsSummary(const std::string& text) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return "-";
  std::vector<std::string> parts;
  for (const auto& [key, value] : j.items()) {
    if (value.is_number()) parts.push_back(absl::StrFormat("%s=%.4g", key, value.get<double>()));
  }
  return parts.empty() ? "-" : absl::StrJoin(parts, " ");
}

}  // namespace

void RegisterModelsCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  CLI::App* cmd = app.add_subcommand("models", "list the served models (ListModels)");
  auto json_out = std::make_shared<bool>(false);
  auto name = std::make_shared<std::string>();
  auto version = std::make_shared<int64_t>(0);
  cmd->add_flag("--json", *json_out, "print a JSON array (config, training summary and metrics included)");
  cmd->add_option("--name", *name, "only this model (GetModel)");
  cmd->add_option("--version", *version, "with --name: this version (0: the newest)")->check(CLI::NonNegativeNumber);
  cmd->callback([&global, &exit_code, json_out, name, version] {
    absl::StatusOr<std::unique_ptr<Client>> client = MakeClient(global);
    if (!client.ok()) {
      exit_code = Fail("models", client.status());
      return;
    }
    absl::StatusOr<std::vector<ModelInfoData>> models;
    if (name->empty()) {
      models = (*client)->ListModels();
    } else if (absl::StatusOr<ModelInfoData> one = (*client)->GetModel(*name, *version); one.ok()) {
      models = std::vector<ModelInfoData>{*std::move(one)};
    } else {
      models = one.status();
    }
    if (!models.ok()) {
      exit_code = Fail("models", models.status());
      return;
    }
    if (*json_out) {
      nlohmann::json all = nlohmann::json::array();
      for (const ModelInfoData& m : *models) all.push_back(ModelJson(m));
      std::printf("%s\n", all.dump(2).c_str());
      return;
    }
    if (models->empty()) {
      std::printf("no models\n");
      return;
    }
    std::printf("%-24s %8s %-12s %-12s %-8s %-10s %-21s %-32s %s\n", "NAME", "VERSION", "VERSIONS", "KIND",
                "LATENT", "ARITHMETIC", "CREATED", "TEMPLATES", "METRICS");
    for (const ModelInfoData& m : *models) {
      std::vector<std::string> categories;
      for (const TemplateInfoData& t : m.templates) {
        categories.push_back(t.category + "(" + std::to_string(t.vertices) + "v)");
      }
      const std::string latent = std::to_string(m.latent_rows) + "x" + std::to_string(m.latent_cols);
      std::printf("%-24s %8lld %-12s %-12s %-8s %-10s %-21s %-32s %s\n", m.name.c_str(),
                  static_cast<long long>(m.version), absl::StrJoin(m.versions, ",").c_str(), m.kind.c_str(),
                  latent.c_str(), m.arithmetic.empty() ? "-" : m.arithmetic.c_str(), m.created_utc.c_str(),
                  absl::StrJoin(categories, " ").c_str(),
                  MetricsSummary(m.metrics_json).c_str());
    }
  });
}

}  // namespace meshae::cli
