// meshae: the command-line client of meshae-server (one subcommand per RPC, plus batch mode).
#include <CLI/CLI.hpp>

#include "client/cli/cli_common.h"

int main(int argc, char** argv) {
  CLI::App app{"meshae: client of the meshae gRPC service (encode meshes into a latent space and back)"};
  app.require_subcommand(1);
  app.fallthrough();  // global flags may also follow the subcommand
  meshae::cli::GlobalOptions global;
  meshae::cli::AddGlobalOptions(app, global);
  int exit_code = 0;
  meshae::cli::RegisterHealthCommand(app, global, exit_code);
  meshae::cli::RegisterModelsCommand(app, global, exit_code);
  meshae::cli::RegisterTrainCommand(app, global, exit_code);
  meshae::cli::RegisterEncodeCommand(app, global, exit_code);
  meshae::cli::RegisterDecodeCommand(app, global, exit_code);
  meshae::cli::RegisterInterpolateCommand(app, global, exit_code);
  meshae::cli::RegisterMatchCommand(app, global, exit_code);
  meshae::cli::RegisterBatchCommand(app, global, exit_code);
  meshae::cli::RegisterOperationCommand(app, global, exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);  // prints the message (or the help)
    return rc == 0 ? 0 : 2;       // usage errors: exit 2
  }
  return exit_code;
}
