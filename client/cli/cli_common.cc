#include "client/cli/cli_common.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/file_util.h"
#include "core/common/status_macros.h"
#include "core/mesh/mesh_io.h"

namespace meshae::cli {

using client::Client;
using client::ClientOptions;
using client::CodeFile;
using client::LatentInputData;
using client::ReadCodeFile;
using client::StatusCodeName;

void AddGlobalOptions(CLI::App& app, GlobalOptions& o) {
  app.add_option("--server", o.server, "the server, HOST:PORT")->required();
  app.add_option("--token-file", o.token_file, "file holding the bearer token (surrounding whitespace ignored)")
      ->check(CLI::ExistingFile);
  app.add_flag("--tls", o.tls, "connect with TLS");
  app.add_option("--tls-ca", o.tls_ca, "PEM file of the CA that signed the server's certificate")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-cert", o.tls_cert, "client certificate (PEM) for mutual TLS")->check(CLI::ExistingFile);
  app.add_option("--tls-key", o.tls_key, "client private key (PEM) for mutual TLS")->check(CLI::ExistingFile);
  app.add_option("--deadline-seconds", o.deadline_seconds, "deadline of each call (each attempt)")
      ->check(CLI::PositiveNumber);
  app.add_option("--max-attempts", o.max_attempts, "attempts per call when the server is UNAVAILABLE")
      ->check(CLI::Range(1, 100));
  app.add_option("--max-message-mib", o.max_message_mib, "largest message sent or received, MiB")
      ->check(CLI::Range(1, 2047));
}

absl::StatusOr<std::unique_ptr<Client>> MakeClient(const GlobalOptions& g, int busy_retries) {
  ClientOptions options;
  options.target = g.server;
  if (!g.token_file.empty()) {
    MESHAE_ASSIGN_OR_RETURN(std::string token, ReadFileToString(g.token_file, int64_t{1} << 20));
    options.token = std::string(absl::StripAsciiWhitespace(token));
    if (options.token.empty()) return absl::InvalidArgumentError(absl::StrCat(g.token_file, " is empty"));
  }
  options.tls = g.tls || !g.tls_ca.empty() || !g.tls_cert.empty() || !g.tls_key.empty();
  options.tls_ca_file = g.tls_ca;
  options.tls_cert_file = g.tls_cert;
  options.tls_key_file = g.tls_key;
  options.deadline = std::chrono::milliseconds(static_cast<int64_t>(std::ceil(g.deadline_seconds * 1000)));
  options.max_attempts = g.max_attempts;
  options.max_message_bytes = g.max_message_mib << 20;
  options.busy_retries = busy_retries;
  return Client::Create(options);
}

int Fail(const std::string& what, const absl::Status& status) {
  std::string message(status.message());
  for (char& c : message) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  std::fprintf(stderr, "meshae: %s: %s [%s]\n", what.c_str(), message.c_str(),
               StatusCodeName(status.code()).c_str());
  return 1;
}

absl::StatusOr<LatentInputData> ReadLatentInput(const std::string& path) {
  if (absl::EndsWithIgnoreCase(path, ".json")) {
    MESHAE_ASSIGN_OR_RETURN(CodeFile file, ReadCodeFile(path));
    return LatentInputData::FromCode(std::move(file.code));
  }
  MESHAE_ASSIGN_OR_RETURN(TriMesh mesh, ReadMesh(path));
  return LatentInputData::FromMesh(std::move(mesh));
}

std::string FormatSeconds(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const int64_t s = static_cast<int64_t>(std::llround(seconds));
  if (s < 60) return absl::StrCat(s, "s");
  if (s < 3600) return absl::StrFormat("%dm%02ds", s / 60, s % 60);
  return absl::StrFormat("%dh%02dm", s / 3600, (s / 60) % 60);
}

ProgressBar::ProgressBar(std::string label) : label_(std::move(label)), tty_(isatty(STDERR_FILENO) == 1) {}

void ProgressBar::Update(int64_t done, int64_t total, const std::string& suffix) {
  constexpr int kWidth = 30;
  const double fraction = total > 0 ? std::min(1.0, static_cast<double>(done) / static_cast<double>(total)) : 0;
  std::string line = label_;
  if (total > 0) {
    const int filled = static_cast<int>(fraction * kWidth);
    line += absl::StrCat(" [", std::string(filled, '#'), std::string(kWidth - filled, '.'), "] ", done, "/", total);
  }
  if (!suffix.empty()) line += " " + suffix;
  if (tty_) {
    const auto now = std::chrono::steady_clock::now();
    if (line == last_line_ || (done < total && now - last_draw_ < std::chrono::milliseconds(100) && drawn_)) return;
    last_draw_ = now;
    std::string padded = line;
    if (padded.size() < last_line_.size()) padded += std::string(last_line_.size() - padded.size(), ' ');
    std::fprintf(stderr, "\r%s", padded.c_str());
    std::fflush(stderr);
    drawn_ = true;
  } else {
    const int decile = total > 0 ? static_cast<int>(fraction * 10) : -1;
    if (line == last_line_ || (total > 0 && decile == last_decile_ && total == last_total_)) return;
    last_total_ = total;
    if (total <= 0 && !last_line_.empty() && line.substr(0, 40) == last_line_.substr(0, 40)) return;
    last_decile_ = decile;
    std::fprintf(stderr, "%s\n", line.c_str());
  }
  last_line_ = line;
}

void ProgressBar::Finish() {
  if (tty_ && drawn_) std::fprintf(stderr, "\n");
  drawn_ = false;
}

}  // namespace meshae::cli
