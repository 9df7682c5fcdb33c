// Runs the meshae-lab binary as a user would, for the end-to-end tests: stdout captured, exit code decoded.
#pragma once

#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace meshae::testing {

struct LabRunResult {
  int exit_code = -1;
  std::string output;  // stdout only
};

// `redirect_stderr` is appended to the command line (e.g. "2>/dev/null" or "2>file").
inline LabRunResult RunLabBinary(const std::string& args, const std::string& redirect_stderr) {
  const std::string command = std::string(MESHAE_LAB_BINARY) + " " + args + " " + redirect_stderr;
  LabRunResult result;
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return result;
  char buffer[4096];
  size_t n;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) result.output.append(buffer, n);
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

}  // namespace meshae::testing
