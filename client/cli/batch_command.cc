// meshae batch encode DIR_OR_LIST --model NAME [--version V] [--template C] --jobs 8 --out RESULTS.jsonl
//                     [--codes-dir DIR]
// DIR_OR_LIST: a directory (every mesh file in it, sorted by name) or a text file with one mesh path per line
// (blank and '#' lines skipped). --jobs worker threads send requests concurrently on one shared Client. One JSON
// line per input, IN INPUT ORDER (each line is written as soon as it and every earlier input are done):
//   {"input", "status": "ok" | gRPC code name, "error", "seconds" (client wall time, reading included),
//    "server_seconds", "template_category", "vertices", "code_file" (with --codes-dir)}
// RESOURCE_EXHAUSTED (the server's queue full) is retried with backoff (--busy-retries, default 10).
// Failures are reported and the batch continues; exit 1 when any input failed.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <system_error>
#include <thread>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "client/cli/cli_common.h"

namespace meshae::cli {

using client::Client;
using client::CodeFile;
using client::EncodeResult;
using client::ListBatchInputs;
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
  int busy_retries = 10;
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
  absl::StatusOr<std::unique_ptr<Client>> client = MakeClient(global, args.busy_retries);
  if (!client.ok()) return Fail("batch encode", client.status());

  const size_t n = inputs->size();
  std::vector<std::string> lines(n);
  std::vector<bool> finished(n, false);
  size_t written = 0, completed = 0, failed = 0;
  std::mutex mu;
  std::atomic<size_t> next{0};
  ProgressBar bar("batch encode");
  const auto start = std::chrono::steady_clock::now();

  auto worker = [&] {
    for (size_t i = next++; i < n; i = next++) {
      const std::string& path = (*inputs)[i];
      const auto t0 = std::chrono::steady_clock::now();
      absl::StatusOr<EncodeResult> result =
          (*client)->EncodeFile(path, args.model, args.version, args.template_category);
      absl::Status status = result.status();
      nlohmann::json j;
      j["input"] = path;
      if (status.ok() && !code_files.empty()) {
        CodeFile file{result->code, result->template_category, result->normalization};
        status = WriteCodeFile(code_files[i], file);
        if (status.ok()) j["code_file"] = code_files[i];
      }
      j["status"] = status.ok() ? "ok" : StatusCodeName(status.code());
      j["error"] = std::string(status.message());
      j["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (result.ok()) {
        j["server_seconds"] = result->timings.total;
        j["template_category"] = result->template_category;
        j["vertices"] = result->vertices;
        j["match_score"] = result->quality.score;
        j["operators_cached"] = result->timings.operators_cached;
      }
      std::lock_guard<std::mutex> lock(mu);
      lines[i] = j.dump();
      finished[i] = true;
      ++completed;
      if (!status.ok()) {
        ++failed;
        std::fprintf(stderr, "%smeshae: batch encode %s: %s [%s]\n", isatty(2) ? "\r" : "", path.c_str(),
                     std::string(status.message()).c_str(), StatusCodeName(status.code()).c_str());
      }
      while (written < n && finished[written]) {
        out << lines[written] << '\n';
        lines[written].clear();
        ++written;
      }
      out.flush();
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      const double eta = elapsed / static_cast<double>(completed) * static_cast<double>(n - completed);
      bar.Update(static_cast<int64_t>(completed), static_cast<int64_t>(n),
                 absl::StrCat(failed, " failed, ETA ", FormatSeconds(eta)));
    }
  };
  std::vector<std::thread> threads;
  const int jobs = std::max(1, std::min<int>(args.jobs, static_cast<int>(n)));
  for (int t = 0; t < jobs; ++t) threads.emplace_back(worker);
  for (std::thread& t : threads) t.join();
  bar.Finish();
  out.close();
  if (!out) return Fail("batch encode", absl::InternalError(args.out + ": write failed"));
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::fprintf(stderr, "batch encode: %zu of %zu ok, %zu failed, %.2f s (%.2f inputs/s); results in %s\n",
               n - failed, n, failed, elapsed, elapsed > 0 ? n / elapsed : 0.0, args.out.c_str());
  return failed == 0 ? 0 : 1;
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
  cmd->add_option("--busy-retries", args->busy_retries,
                  "retries (with backoff) of an input the server answers RESOURCE_EXHAUSTED (queue full)")
      ->check(CLI::Range(0, 1000));
  cmd->add_option("--codes-dir", args->codes_dir, "also write each code as DIR/<stem>.json");
  cmd->callback([&global, &exit_code, args] { exit_code = RunBatchEncode(global, *args); });
}

}  // namespace meshae::cli
