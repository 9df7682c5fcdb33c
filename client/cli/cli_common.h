// Shared pieces of the `meshae` CLI: global flags, the client they make, error lines, a progress bar.
// Flags are read only here and in each command's Register function; the library below takes client::ClientOptions.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/meshae_client.h"

namespace meshae::cli {

struct GlobalOptions {
  std::string server;
  std::string token_file;
  bool tls = false;
  std::string tls_ca;
  std::string tls_cert;
  std::string tls_key;
  double deadline_seconds = 60;
  int max_attempts = 4;
  int64_t max_message_mib = 64;
};

void AddGlobalOptions(CLI::App& app, GlobalOptions& options);
absl::StatusOr<std::unique_ptr<client::Client>> MakeClient(const GlobalOptions& options, int busy_retries = 0);

// Prints "meshae: <what>: <message> [CODE]" on stderr and returns 1.
int Fail(const std::string& what, const absl::Status& status);

// Reads a mesh file or, for a .json path, a CODE.json, as an Interpolate / Combine input.
absl::StatusOr<client::LatentInputData> ReadLatentInput(const std::string& path);

// A one-line progress bar on stderr: redrawn in place on a terminal, otherwise a line per 10% (and at the end).
class ProgressBar {
 public:
  explicit ProgressBar(std::string label);
  // done of total (total <= 0: unknown); suffix: free text after the bar.
  void Update(int64_t done, int64_t total, const std::string& suffix = "");
  void Finish();  // ends the line on a terminal

 private:
  std::string label_;
  bool tty_;
  bool drawn_ = false;
  int last_decile_ = -1;
  int64_t last_total_ = -1;
  std::string last_line_;
  std::chrono::steady_clock::time_point last_draw_{};
};

std::string FormatSeconds(double seconds);  // "12s", "3m04s", "1h02m"

// Registration of every subcommand (one file each). `exit_code` receives the command's result.
void RegisterHealthCommand(CLI::App& app, const GlobalOptions& global, int& exit_code);
void RegisterModelsCommand(CLI::App& app, const GlobalOptions& global, int& exit_code);
void RegisterTrainCommand(CLI::App& app, const GlobalOptions& global, int& exit_code);
void RegisterEncodeCommand(CLI::App& app, const GlobalOptions& global, int& exit_code);
void RegisterDecodeCommand(CLI::App& app, const GlobalOptions& global, int& exit_code);
void RegisterInterpolateCommand(CLI::App& app, const GlobalOptions& global, int& exit_code);
void RegisterMatchCommand(CLI::App& app, const GlobalOptions& global, int& exit_code);
void RegisterBatchCommand(CLI::App& app, const GlobalOptions& global, int& exit_code);
void RegisterOperationCommand(CLI::App& app, const GlobalOptions& global, int& exit_code);

}  // namespace meshae::cli
