// meshae health: grpc.health.v1 Check of the whole server; prints SERVING or NOT_SERVING, exit 0 only when serving.
#include <cstdio>

#include "client/cli/cli_common.h"

namespace meshae::cli {

using client::Client;

void RegisterHealthCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  CLI::App* cmd = app.add_subcommand("health", "ask the server whether it is serving (exit 0 only when it is)");
  cmd->callback([&global, &exit_code] {
    absl::StatusOr<std::unique_ptr<Client>> client = MakeClient(global);
    if (!client.ok()) {
      exit_code = Fail("health", client.status());
      return;
    }
    absl::StatusOr<bool> serving = (*client)->Health();
    if (!serving.ok()) {
      exit_code = Fail("health", serving.status());
      return;
    }
    std::printf("%s\n", *serving ? "SERVING" : "NOT_SERVING");
    exit_code = *serving ? 0 : 1;
  });
}

}  // namespace meshae::cli
