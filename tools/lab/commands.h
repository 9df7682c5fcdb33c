// meshae-lab subcommands. Each Register* adds one subcommand to the app; flags are parsed into an options struct
// that the command's Run function takes, so the work itself never reads flags. The command's exit code is
// stored in `exit_code` for main() to return.
#pragma once

#include <CLI/CLI.hpp>

namespace meshae::lab {

void RegisterSpectrumCommand(CLI::App& app, int& exit_code);
void RegisterValidateCommand(CLI::App& app, int& exit_code);
void RegisterConvertCommand(CLI::App& app, int& exit_code);
void RegisterSynthCommand(CLI::App& app, int& exit_code);
void RegisterSurveyCommand(CLI::App& app, int& exit_code);
void RegisterMatchCommand(CLI::App& app, int& exit_code);
void RegisterMatchEvalCommand(CLI::App& app, int& exit_code);
void RegisterFmnCommand(CLI::App& app, int& exit_code);
void RegisterCodecEvalCommand(CLI::App& app, int& exit_code);
void RegisterBenchEncodeCommand(CLI::App& app, int& exit_code);
void RegisterTrainCommand(CLI::App& app, int& exit_code);
void RegisterEvalCommand(CLI::App& app, int& exit_code);
void RegisterRenderCommand(CLI::App& app, int& exit_code);
void RegisterBenchDiffusionNetCommand(CLI::App& app, int& exit_code);
void RegisterBenchMatcherCommand(CLI::App& app, int& exit_code);

}  // namespace meshae::lab
