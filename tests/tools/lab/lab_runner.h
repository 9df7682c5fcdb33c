// Runs the meshae-lab binary as a user would, for the end-to-end tests: stdout captured, exit code decoded.
#pragma once

#include <string>

#include "tests/testing/run_command.h"

namespace meshae::testing {

using LabRunResult = CommandResult;  // output: stdout only

// `redirect_stderr` is appended to the command line (e.g. "2>/dev/null" or "2>file").
inline LabRunResult RunLabBinary(const std::string& args, const std::string& redirect_stderr) {
  return RunCommand(std::string(MESHAE_LAB_BINARY) + " " + args + " " + redirect_stderr);
}

}  // namespace meshae::testing
