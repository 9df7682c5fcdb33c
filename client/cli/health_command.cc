// meshae health [--model NAME | --service NAME]: grpc.health.v1 Check of the whole server (every model included),
// of one model, or of any health service name (meshae.v1.Meshae: whether it takes calls); prints SERVING or
// NOT_SERVING, exit 0 only when serving.
#include <cstdio>
#include <memory>
#include <string>

#include "client/cli/cli_common.h"

namespace meshae::cli {

using client::Client;

void RegisterHealthCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  CLI::App* cmd = app.add_subcommand("health", "ask the server whether it is serving (exit 0 only when it is)");
  auto service = std::make_shared<std::string>();
  auto model = std::make_shared<std::string>();
  auto* model_option = cmd->add_option("--model", *model, "one model: SERVING when its newest version is served");
  cmd->add_option("--service", *service,
                  "a health service name (\"\": the whole server; meshae.v1.Meshae: whether it takes calls)")
      ->excludes(model_option);
  cmd->callback([&global, &exit_code, service, model] {
    absl::StatusOr<std::unique_ptr<Client>> client = MakeClient(global);
    if (!client.ok()) {
      exit_code = Fail("health", client.status());
      return;
    }
    absl::StatusOr<bool> serving = (*client)->Health(model->empty() ? *service : "meshae.v1.Meshae/" + *model);
    if (!serving.ok()) {
      exit_code = Fail("health", serving.status());
      return;
    }
    std::printf("%s\n", *serving ? "SERVING" : "NOT_SERVING");
    exit_code = *serving ? 0 : 1;
  });
}

}  // namespace meshae::cli
