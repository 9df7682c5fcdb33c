// meshae batch encode DIR_OR_LIST --model NAME [--version V] [--template C] --jobs 8 --out RESULTS.jsonl
//                     [--codes-dir DIR] [--retry-seconds 120]
// DIR_OR_LIST: a directory (every mesh file in it, sorted by name) or a text file with one mesh path per line
// (blank and '#' lines skipped). Requests are sent concurrently on one shared Client. One JSON
// line per input, IN INPUT ORDER (each line is written as soon as it and every earlier input are done):
//   {"input", "status": "ok" | gRPC code name, "error", "seconds" (client wall time from the first attempt, reading
//    and retries included), "attempts" (1 unless the server refused it), "server_seconds", "template_category",
//    "vertices", "code_file" (with --codes-dir)}
// The scheduling is RunBatch (client/batch_runner.h): up to --jobs requests in flight; an input the server refuses
// as busy (its queue full) or UNAVAILABLE is requeued, not failed, and sent again after a backoff, the in-flight
// limit halved (at least 1) and grown back by about 1 per limit successes, never above --jobs. An input fails for an
// answer that is not retryable (a broken or too-large mesh, an unknown model, ...) or when it has been refused for
// --retry-seconds (default 120; 0: a refusal fails it at once). Failures are reported and the batch continues; the
// summary on stderr gives the retries and the concurrency it settled at; exit 1 when any input failed.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <system_error>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "client/batch_runner.h"
#include "client/cli/cli_common.h"

namespace meshae::cli {

using client::BatchCallbacks;
using client::BatchItemOutcome;
using client::BatchRunOptions;
using client::BatchRunStats;
using client::Client;
using client::CodeFile;
using client::EncodeResult;
using client::ListBatchInputs;
using client::RetryWait;
using client::RunBatch;
using client::StatusCodeName;
using client::WriteCodeFile;

namespace {

struct BatchArgs {
  std::string inputs;
  std::string model;
  int64_t version = 0;
  std::string template_category;
  int jobs = 8;
  std::string out;
  std::string codes_dir;
  double retry_seconds = 120;  // per input, from its first refusal
};

// Code file names: the input's stem, with "-<index>" when two inputs share a stem.
std::vector<std::string> CodeFileNames(const std::vector<std::string>& inputs, const std::string& dir) {
  std::map<std::string, int> count;
  for (const std::string& p : inputs) ++count[std::filesystem::path(p).stem().string()];
  std::vector<std::string> names;
  for (size_t i = 0; i < inputs.size(); ++i) {
    const std::string stem = std::filesystem::path(inputs[i]).stem().string();
    const std::string name = count[stem] > 1 ? absl::StrCat(stem, "-", i, ".json") : stem + ".json";
    names.push_back((std::filesystem::path(dir) / name).string());
  }
  return names;
}

int RunBatchEncode(const GlobalOptions& global, const BatchArgs& args) {
  absl::StatusOr<std::vector<std::string>> inputs = ListBatchInputs(args.inputs);
  if (!inputs.ok()) return Fail("batch encode", inputs.status());
  std::vector<std::string> code_files;
  if (!args.codes_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(args.codes_dir, ec);
    if (ec) return Fail("batch encode", absl::InternalError(args.codes_dir + ": " + ec.message()));
    code_files = CodeFileNames(*inputs, args.codes_dir);
  }
  std::ofstream out(args.out, std::ios::binary | std::ios::trunc);
  if (!out) return Fail("batch encode", absl::InternalError(args.out + ": cannot open for writing"));
  // busy_retries 0: a busy refusal comes back to RunBatch, which requeues the input and lowers the concurrency
  // (retrying inside the call would hold a slot and hide the back-pressure from it).
  absl::StatusOr<std::unique_ptr<Client>> client = MakeClient(global, /*busy_retries=*/0);
  if (!client.ok()) return Fail("batch encode", client.status());

  const size_t n = inputs->size();
  // Per input, touched only by the attempt running for it and then by on_finished (RunBatch orders the two).
  std::vector<std::optional<EncodeResult>> results(n);
  std::vector<std::optional<std::chrono::steady_clock::time_point>> first_sent(n);
  std::vector<std::string> lines(n);
  std::vector<bool> finished(n, false);
  size_t written = 0;
  ProgressBar bar("batch encode");
  const auto start = std::chrono::steady_clock::now();
  auto progress = [&](const BatchRunStats& stats) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double eta = stats.finished > 0 ? elapsed / static_cast<double>(stats.finished) *
                                                static_cast<double>(n - stats.finished)
                                          : -1;
    std::string suffix = absl::StrCat(stats.failed, " failed");
    if (stats.retries > 0) absl::StrAppend(&suffix, ", ", stats.retries, " retries, concurrency ", stats.limit);
    absl::StrAppend(&suffix, ", ETA ", FormatSeconds(eta));
    bar.Update(static_cast<int64_t>(stats.finished), static_cast<int64_t>(n), suffix);
  };

  BatchRunOptions options;
  options.max_in_flight = std::max(1, std::min<int>(args.jobs, static_cast<int>(n)));
  options.retry.max_retry_time = std::chrono::milliseconds(static_cast<int64_t>(args.retry_seconds * 1000));
  BatchCallbacks callbacks;
  callbacks.attempt = [&](size_t i) -> absl::Status {
    if (!first_sent[i]) first_sent[i] = std::chrono::steady_clock::now();
    absl::StatusOr<EncodeResult> result =
        (*client)->EncodeFile((*inputs)[i], args.model, args.version, args.template_category);
    if (!result.ok()) return result.status();
    if (!code_files.empty()) {
      CodeFile file{result->code, result->template_category, result->normalization};
      if (absl::Status written_code = WriteCodeFile(code_files[i], file); !written_code.ok()) return written_code;
    }
    results[i] = *std::move(result);
    return absl::OkStatus();
  };
  callbacks.on_retry = [&](size_t, const RetryWait&, const BatchRunStats& stats) { progress(stats); };
  callbacks.on_finished = [&](const BatchItemOutcome& outcome, const BatchRunStats& stats) {
    const size_t i = outcome.index;
    const std::string& path = (*inputs)[i];
    const absl::Status& status = outcome.status;
    nlohmann::json j;
    j["input"] = path;
    if (status.ok() && !code_files.empty()) j["code_file"] = code_files[i];
    j["status"] = status.ok() ? "ok" : StatusCodeName(status.code());
    j["error"] = std::string(status.message());
    j["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() -
                                                 first_sent[i].value_or(std::chrono::steady_clock::now()))
                       .count();
    j["attempts"] = outcome.attempts;
    if (status.ok() && results[i]) {
      const EncodeResult& result = *results[i];
      j["server_seconds"] = result.timings.total;
      j["template_category"] = result.template_category;
      j["vertices"] = result.vertices;
      j["match_score"] = result.quality.score;
      j["operators_cached"] = result.timings.operators_cached;
    }
    results[i].reset();
    lines[i] = j.dump();
    finished[i] = true;
    if (!status.ok()) {
      std::fprintf(stderr, "%smeshae: batch encode %s: %s [%s]\n", isatty(2) ? "\r" : "", path.c_str(),
                   std::string(status.message()).c_str(), StatusCodeName(status.code()).c_str());
    }
    while (written < n && finished[written]) {
      out << lines[written] << '\n';
      lines[written].clear();
      ++written;
    }
    out.flush();
    progress(stats);
  };
  const BatchRunStats stats = RunBatch(n, options, callbacks);
  bar.Finish();
  out.close();
  if (!out) return Fail("batch encode", absl::InternalError(args.out + ": write failed"));
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::string retried;
  if (stats.retries > 0) {
    retried = absl::StrCat(", ", stats.retries, " retries (", stats.busy_refusals + stats.unavailable_refusals,
                           " refusals: ", stats.busy_refusals, " busy, ", stats.unavailable_refusals,
                           " unavailable), concurrency settled at ", stats.limit, " of ", stats.max_in_flight,
                           " (lowest ", stats.lowest_limit, ")");
  } else {
    retried = absl::StrCat(", 0 retries, concurrency ", stats.limit);
  }
  std::fprintf(stderr, "batch encode: %zu of %zu ok, %zu failed, %.2f s (%.2f inputs/s)%s; results in %s\n",
               stats.succeeded, n, stats.failed, elapsed, elapsed > 0 ? n / elapsed : 0.0, retried.c_str(),
               args.out.c_str());
  return stats.failed == 0 ? 0 : 1;
}

}  // namespace

void RegisterBatchCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  CLI::App* batch = app.add_subcommand("batch", "batch mode over many meshes");
  batch->require_subcommand(1);
  CLI::App* cmd = batch->add_subcommand("encode", "encode every mesh of a directory or list file, concurrently");
  auto args = std::make_shared<BatchArgs>();
  cmd->add_option("inputs", args->inputs, "a directory of mesh files, or a text file with one path per line")
      ->required()
      ->check(CLI::ExistingPath);
  cmd->add_option("--model", args->model, "model name")->required();
  cmd->add_option("--version", args->version, "model version (0: the newest)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--template", args->template_category, "template category (default: the best match)");
  cmd->add_option("--jobs", args->jobs, "concurrent requests")->check(CLI::Range(1, 1024));
  cmd->add_option("--out", args->out, "results, one JSON line per input in input order")->required();
  cmd->add_option("--retry-seconds", args->retry_seconds,
                  "how long an input the server refuses as busy (queue full) or unavailable is sent again, with "
                  "backoff and a lower concurrency, before it fails; 0: fail it at once")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--codes-dir", args->codes_dir, "also write each code as DIR/<stem>.json");
  cmd->callback([&global, &exit_code, args] { exit_code = RunBatchEncode(global, *args); });
}

}  // namespace meshae::cli
