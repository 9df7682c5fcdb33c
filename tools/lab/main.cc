// meshae-lab: the offline tool for meshae's numerical core (no server involved).
#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "core/common/blas_runtime.h"
#include "core/common/memory_reuse.h"
#include "tools/lab/commands.h"

int main(int argc, char** argv) {
  meshae::EnsureFastMathRuntime(argc, argv);
  meshae::ConfigureMemoryReuse();  // training and benchmarks free and reallocate the same large tensors
  // Logs (e.g. the model store's) go to stderr: stdout carries the commands' results, often JSON.
  spdlog::set_default_logger(spdlog::stderr_color_mt("meshae-lab"));
  CLI::App app{"meshae-lab: offline tools for meshae (spectra, validation, conversion, synthetic data)"};
  app.require_subcommand(1);
  int exit_code = 0;
  meshae::lab::RegisterSpectrumCommand(app, exit_code);
  meshae::lab::RegisterValidateCommand(app, exit_code);
  meshae::lab::RegisterConvertCommand(app, exit_code);
  meshae::lab::RegisterSynthCommand(app, exit_code);
  meshae::lab::RegisterSurveyCommand(app, exit_code);
  meshae::lab::RegisterMatchCommand(app, exit_code);
  meshae::lab::RegisterMatchEvalCommand(app, exit_code);
  meshae::lab::RegisterFmnCommand(app, exit_code);
  meshae::lab::RegisterCodecEvalCommand(app, exit_code);
  meshae::lab::RegisterBenchEncodeCommand(app, exit_code);
  meshae::lab::RegisterTrainCommand(app, exit_code);
  meshae::lab::RegisterEvalCommand(app, exit_code);
  meshae::lab::RegisterRenderCommand(app, exit_code);
  meshae::lab::RegisterBenchDiffusionNetCommand(app, exit_code);
  meshae::lab::RegisterBenchMatcherCommand(app, exit_code);  // after the bench group exists
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return exit_code;
}
