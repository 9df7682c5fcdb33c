// meshae-server: serves the models of a model store over gRPC (docs/design.md section 9).
//   meshae-server --listen HOST:PORT --model-store DIR [--data-root DIR] [--workers N] [--torch-threads N] ...
// Prints "meshae-server listening on HOST:PORT" on stdout once it serves (port 0 picks a free one). SIGTERM or
// SIGINT: health NOT_SERVING (server/health_reporter.h), training jobs cancelled, in-flight calls drained for --shutdown-grace-seconds,
// exit 0.
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/server_credentials.h>
#include <grpcpp/server.h>
#include <grpcpp/server_builder.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "absl/strings/str_cat.h"
#include "core/common/blas_runtime.h"
#include "core/common/memory_reuse.h"
#include "core/common/status_macros.h"
#include "core/mesh/mesh_ingest.h"
#include "core/nn/matmul_precision.h"
#include "core/nn/torch_runtime.h"
#include "core/service/codec_loader.h"
#include "core/service/latent_service.h"
#include "core/service/training_jobs.h"
#include "core/spectral/operator_cache.h"
#include "core/store/model_store.h"
#include "server/auth.h"
#include "server/health_reporter.h"
#include "server/meshae_service.h"
#include "server/metrics.h"
#include "server/server_config.h"
#include "server/upload_area.h"
#include "server/worker_pool.h"

namespace {

using meshae::server::ServerConfig;

int g_signal_pipe = -1;
std::atomic<bool> g_stopped{false};  // Run has finished its orderly shutdown: the watchdog has nothing to do

extern "C" void OnSignal(int signal_number) {
  const int saved = errno;
  const unsigned char byte = static_cast<unsigned char>(signal_number);
  if (write(g_signal_pipe, &byte, 1) < 0) {
  }
  errno = saved;
}

bool ReadFile(const std::string& path, std::string* out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream s;
  s << in.rdbuf();
  *out = s.str();
  return true;
}

// Plain text, TLS, or mutual TLS, from the flags; InvalidArgument naming the flag for a bad combination or an
// unreadable file.
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeCredentials(const ServerConfig& config) {
  if (config.tls_cert.empty() && config.tls_key.empty()) {
    if (!config.tls_client_ca.empty()) {
      return absl::InvalidArgumentError("--tls-client-ca needs --tls-cert and --tls-key");
    }
    return grpc::InsecureServerCredentials();
  }
  if (config.tls_cert.empty() || config.tls_key.empty()) {
    return absl::InvalidArgumentError("--tls-cert and --tls-key go together");
  }
  grpc::SslServerCredentialsOptions ssl(config.tls_client_ca.empty()
                                            ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
                                            : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
  grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
  if (!ReadFile(config.tls_key, &pair.private_key) || !ReadFile(config.tls_cert, &pair.cert_chain)) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot read --tls-key ", config.tls_key, " or --tls-cert ", config.tls_cert));
  }
  ssl.pem_key_cert_pairs.push_back(pair);
  if (!config.tls_client_ca.empty() && !ReadFile(config.tls_client_ca, &ssl.pem_root_certs)) {
    return absl::InvalidArgumentError(absl::StrCat("cannot read --tls-client-ca ", config.tls_client_ca));
  }
  return grpc::SslServerCredentials(ssl);
}

// LibTorch's threads and the inference precision (--torch-threads, --matmul-precision), logged.
absl::StatusOr<meshae::CodecLoadOptions> ConfigureInference(const ServerConfig& config) {
  const int torch_threads =
      config.torch_threads > 0
          ? config.torch_threads
          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / std::max(1, config.workers));
  meshae::nn::ConfigureTorchThreads(torch_threads);
  meshae::nn::LogTorchRuntime();
  absl::StatusOr<meshae::CodecLoadOptions> codec_load = meshae::ParseCodecLoadPrecision(config.matmul_precision);
  if (!codec_load.ok()) return meshae::Annotate(codec_load.status(), "--matmul-precision");
  if (codec_load->matmul_precision) {
    meshae::nn::SetDefaultMatmulPrecision(*codec_load->matmul_precision);  // warns when bfloat16 is emulated
    spdlog::info("matmul precision of inference: {} for every model", config.matmul_precision);
  } else {
    spdlog::info("matmul precision of inference: each model's training precision ({})",
                 meshae::nn::CpuHasNativeBFloat16() ? "this CPU multiplies bfloat16 natively"
                                                    : "bfloat16 models in float32: this CPU only emulates bfloat16");
  }
  return *codec_load;
}

// The one policy every client mesh is ingested under, from the caps on the command line.
meshae::MeshIngestPolicy IngestPolicy(const ServerConfig& config) {
  meshae::MeshIngestPolicy policy;
  policy.max_draco_bytes = config.max_message_bytes;
  policy.validation.inspect.limits = {config.max_vertices, config.max_faces};
  return policy;
}

// Loads the store's versions (refusing to start on a store it cannot read) and logs what it serves and refuses.
absl::Status LoadStore(meshae::ModelStore& store, const ServerConfig& config) {
  if (absl::Status s = store.Rescan(); !s.ok()) {
    return meshae::Annotate(s, absl::StrCat("loading the model store ", config.model_store));
  }
  for (const auto& model : store.List()) {
    spdlog::info("serving model {} version {} ({})", model->manifest.name, model->manifest.version,
                 model->manifest.kind);
  }
  for (const auto& refused : store.Refused()) {
    spdlog::warn("refused model {} version {}: {}", refused.name, refused.version, refused.reason);
  }
  return absl::OkStatus();
}

// What runs while the server serves: the store's rescans, and the shutdown on a signal (health NOT_SERVING,
// training jobs cancelled, in-flight calls drained for the grace period).
struct ServingLoop {
  ServingLoop(const ServerConfig& c, meshae::ModelStore& s, meshae::server::HealthReporter& h, meshae::TrainingJobs& j,
              meshae::server::WorkerPool& p, meshae::server::WorkerPool& tp, grpc::Server& g, int fd)
      : config(c), store(s), health(h), jobs(j), pool(p), training_pool(tp), server(g), signal_fd(fd) {}

  const ServerConfig& config;
  meshae::ModelStore& store;
  meshae::server::HealthReporter& health;
  meshae::TrainingJobs& jobs;
  meshae::server::WorkerPool& pool;
  meshae::server::WorkerPool& training_pool;
  grpc::Server& server;
  int signal_fd;

  std::mutex stop_mutex;
  std::condition_variable stop_cv;
  bool stopping = false;

  void Rescan() {
    const auto period = std::chrono::duration_cast<std::chrono::milliseconds>(
        std::chrono::duration<double>(std::max(0.1, config.rescan_seconds)));
    std::unique_lock<std::mutex> lock(stop_mutex);
    while (!stop_cv.wait_for(lock, period, [&] { return stopping; })) {
      lock.unlock();
      if (absl::Status s = store.Rescan(); !s.ok()) spdlog::warn("rescan: {}", s.ToString());
      lock.lock();
      if (!stopping) health.Update(store, /*taking_calls=*/true);
    }
  }

  void StopOnSignal() {
    unsigned char signal_number = 0;
    while (read(signal_fd, &signal_number, 1) < 0 && errno == EINTR) {
    }
    const double limit = config.shutdown_limit_seconds >= 0
                             ? std::max(config.shutdown_limit_seconds, config.shutdown_grace_seconds)
                             : config.shutdown_grace_seconds + 15;
    spdlog::info("signal {}: shutting down (grace {} s, limit {} s)", static_cast<int>(signal_number),
                 config.shutdown_grace_seconds, limit);
    // The bound: a detached watchdog that ends the process if the orderly shutdown below has not by then. Nothing
    // is lost by it: versions are published by one rename, and a training job left running is recorded as such
    // and reported INTERRUPTED (resumable) by the next start.
    std::thread([this, limit] {
      std::this_thread::sleep_for(std::chrono::duration<double>(limit));
      if (g_stopped.load()) return;
      spdlog::error("shutdown did not finish within {} s ({} calls running, {} queued); exiting without waiting",
                    limit, pool.running() + training_pool.running(), pool.queued() + training_pool.queued());
      spdlog::default_logger()->flush();
      std::_Exit(3);
    }).detach();
    {
      std::lock_guard<std::mutex> lock(stop_mutex);
      stopping = true;
      health.Update(store, /*taking_calls=*/false);
    }
    stop_cv.notify_all();
    jobs.Shutdown();
    const auto grace = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(std::max(0.0, config.shutdown_grace_seconds)));
    const auto pool_deadline = std::chrono::steady_clock::now() + grace;
    std::thread drain([&] {
      pool.Shutdown(pool_deadline);
      training_pool.Shutdown(pool_deadline);
    });
    server.Shutdown(std::chrono::system_clock::now() +
                    std::chrono::duration_cast<std::chrono::system_clock::duration>(grace));
    drain.join();
  }
};

// The signal handler writes the signal's number to this pipe; ServingLoop::StopOnSignal reads it.
int InstallSignalPipe() {
  int pipe_fds[2];
  if (pipe(pipe_fds) != 0) return -1;
  g_signal_pipe = pipe_fds[1];
  struct sigaction action {};
  action.sa_handler = OnSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGTERM, &action, nullptr);
  sigaction(SIGINT, &action, nullptr);
  return pipe_fds[0];
}

std::unique_ptr<grpc::Server> StartServer(const ServerConfig& config, grpc::Service* service,
                                          std::shared_ptr<grpc::ServerCredentials> credentials, int* port) {
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(config.listen, std::move(credentials), port);
  const int max_message = static_cast<int>(std::min<int64_t>(config.max_message_bytes, INT32_MAX));
  builder.SetMaxReceiveMessageSize(max_message);
  builder.SetMaxSendMessageSize(max_message);
  builder.RegisterService(service);
  return builder.BuildAndStart();
}

int Fail(const std::string& what, const absl::Status& status) {
  spdlog::error("{}: {}", what, status.ToString());
  return 1;
}

int Run(const ServerConfig& config) {
  namespace ms = meshae::server;
  const int signal_fd = InstallSignalPipe();
  if (signal_fd < 0) return Fail("pipe", absl::InternalError(std::strerror(errno)));
  std::string token;
  if (!config.token_file.empty()) {
    absl::StatusOr<std::string> t = ms::ReadTokenFile(config.token_file);
    if (!t.ok()) return Fail("--token-file", t.status());
    token = *t;
  }
  absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> credentials = MakeCredentials(config);
  if (!credentials.ok()) return Fail("TLS", credentials.status());
  absl::StatusOr<meshae::CodecLoadOptions> codec_load = ConfigureInference(config);
  if (!codec_load.ok()) return Fail("inference", codec_load.status());
  meshae::ModelStoreOptions store_options;
  // A version is listed only once its codec has loaded, exactly as it will be served.
  store_options.check_loaded = [load = *codec_load](const meshae::StoredModel& model) {
    return meshae::CheckStoredModelLoads(model, load);
  };
  absl::StatusOr<std::unique_ptr<meshae::ModelStore>> store =
      meshae::ModelStore::Open(config.model_store, store_options);
  if (!store.ok()) return Fail("--model-store", store.status());
  // This process's own upload area: other replicas on the same store keep theirs.
  absl::StatusOr<std::unique_ptr<ms::UploadArea>> uploads =
      ms::UploadArea::Open((std::filesystem::path(config.model_store) / ".uploads").string());
  if (!uploads.ok()) return Fail("--model-store uploads", uploads.status());

  meshae::OperatorCacheOptions cache_options;
  cache_options.max_memory_bytes = static_cast<size_t>(config.cache_bytes);
  meshae::OperatorCache cache(cache_options);
  meshae::LatentServiceOptions latent_options;
  latent_options.matmul_precision = codec_load->matmul_precision;
  latent_options.ingest = IngestPolicy(config);
  meshae::LatentService latent(store->get(), &cache, latent_options);
  meshae::TrainingJobsOptions jobs_options;
  // Shared by the replicas on the store: an operation outlives its server and is resumable after a restart.
  jobs_options.records_dir = (std::filesystem::path(config.model_store) / ".operations").string();
  meshae::TrainingJobs jobs(store->get(), &cache, jobs_options);
  for (const meshae::OperationRecord& op : jobs.recovered()) {
    spdlog::warn("operation {} (model {}) is interrupted: {}", op.status.id, op.status.model_name,
                 std::string(op.status.error.message()));
  }
  const int workers = std::max(1, config.workers);
  ms::WorkerPool pool(workers, config.queue < 0 ? 2 * workers : config.queue);
  // Train's own work (dataset lookup, upload writing) on one thread, queued like the jobs it starts.
  ms::WorkerPool training_pool(1, meshae::TrainingJobsOptions{}.max_queued);
  std::unique_ptr<ms::ServerMetrics> metrics;
  if (!config.metrics_listen.empty()) {
    absl::StatusOr<std::unique_ptr<ms::ServerMetrics>> started = ms::ServerMetrics::Start(
        config.metrics_listen, {&pool, &training_pool, &cache, store->get(), &jobs});
    if (!started.ok()) return Fail("--metrics-listen", started.status());
    metrics = *std::move(started);
    const std::string metrics_host = config.metrics_listen.substr(0, config.metrics_listen.rfind(':'));
    std::printf("meshae-server metrics on %s:%d\n", metrics_host.c_str(), metrics->port());
    spdlog::info("metrics: http://{}:{}/metrics", metrics_host, metrics->port());
  }
  ms::MeshaeServiceOptions service_options;
  service_options.observer = metrics.get();
  service_options.convert.max_code_entries = latent_options.max_code_entries;
  service_options.data_root = config.data_root;
  service_options.upload_root = (*uploads)->directory();
  service_options.token = token;
  service_options.max_watchers = config.max_watchers;
  auto service = std::make_unique<ms::MeshaeServiceImpl>(&latent, &jobs, store->get(), &pool, service_options,
                                                         &training_pool);

  int port = 0;
  std::unique_ptr<grpc::Server> server = StartServer(config, service.get(), *credentials, &port);
  if (!server || port == 0) return Fail("--listen", absl::UnavailableError("cannot listen on " + config.listen));
  ms::HealthReporter health(server->GetHealthCheckService());
  health.Update(**store, /*taking_calls=*/false);
  if (absl::Status s = LoadStore(**store, config); !s.ok()) {
    server->Shutdown();
    return Fail("--model-store", s);
  }
  health.Update(**store, /*taking_calls=*/true);
  const std::string host = config.listen.substr(0, config.listen.rfind(':'));
  std::printf("meshae-server listening on %s:%d\n", host.c_str(), port);
  std::fflush(stdout);
  spdlog::info("{} workers, queue {}, store {}, data root {}{}{}", workers, pool.max_queued(), config.model_store,
               config.data_root.empty() ? "(none)" : config.data_root, token.empty() ? "" : ", token auth",
               config.tls_cert.empty() ? "" : ", TLS");

  ServingLoop loop(config, **store, health, jobs, pool, training_pool, *server, signal_fd);
  std::thread rescanner([&] { loop.Rescan(); });
  std::thread signal_thread([&] { loop.StopOnSignal(); });
  server->Wait();
  signal_thread.join();
  rescanner.join();
  g_stopped.store(true);
  server.reset();
  service.reset();
  spdlog::info("stopped");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // Before anything else: may re-execute the server with OpenBLAS's right kernels (core/common/blas_runtime.h).
  meshae::EnsureFastMathRuntime(argc, argv);
  meshae::ConfigureMemoryReuse();  // Encode, Decode and Train reallocate the same large buffers call after call
  ServerConfig config;
  CLI::App app{"meshae-server: encode meshes into a shared latent space over gRPC"};
  app.add_option("--listen", config.listen, "HOST:PORT to listen on (port 0: any free port)")->required();
  app.add_option("--model-store", config.model_store, "model store directory")->required();
  app.add_option("--data-root", config.data_root, "directory holding the datasets Train may name")
      ->check(CLI::ExistingDirectory);
  app.add_option("--workers", config.workers, "worker threads for heavy calls")->check(CLI::Range(1, 256));
  app.add_option("--queue", config.queue, "queued calls beyond the running ones (default 2 x workers)")
      ->check(CLI::Range(0, 1 << 20));
  app.add_option("--token-file", config.token_file, "require 'authorization: Bearer <token>' (file content)")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-cert", config.tls_cert, "PEM certificate chain")->check(CLI::ExistingFile);
  app.add_option("--tls-key", config.tls_key, "PEM private key")->check(CLI::ExistingFile);
  app.add_option("--tls-client-ca", config.tls_client_ca, "PEM CA: require and verify client certificates")
      ->check(CLI::ExistingFile);
  app.add_option("--max-message-bytes", config.max_message_bytes, "largest request or response")
      ->check(CLI::Range(int64_t{1024}, int64_t{INT32_MAX}));
  app.add_option("--max-vertices", config.max_vertices, "vertex cap per mesh")->check(CLI::PositiveNumber);
  app.add_option("--max-faces", config.max_faces, "face cap per mesh")->check(CLI::PositiveNumber);
  app.add_option("--cache-bytes", config.cache_bytes, "operator cache memory")->check(CLI::NonNegativeNumber);
  app.add_option("--rescan-seconds", config.rescan_seconds, "model store rescan period")
      ->check(CLI::PositiveNumber);
  app.add_option("--shutdown-grace-seconds", config.shutdown_grace_seconds,
                 "drain time on SIGTERM; calls still running after it are cancelled")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--shutdown-limit-seconds", config.shutdown_limit_seconds,
                 "bound on the whole shutdown, after which the process exits (status 3) whatever still runs "
                 "(default: the grace + 15 s)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--max-watchers", config.max_watchers, "concurrent WatchOperation streams")
      ->check(CLI::Range(1, 4096));
  app.add_option("--torch-threads", config.torch_threads,
                 "LibTorch and BLAS threads (default: max(1, hardware threads / workers))")
      ->check(CLI::Range(1, 1024));
  app.add_option("--matmul-precision", config.matmul_precision,
                 "precision of the networks' products for inference: model (default: each model in the precision it "
                 "was trained in, float32 where this CPU only emulates bfloat16), float32 or bfloat16 (every model; "
                 "bfloat16 is ~2x faster on CPUs with AMX / AVX-512 BF16). A Train request chooses its own")
      ->check(CLI::IsMember({"model", "float32", "bfloat16"}));
  app.add_option("--metrics-listen", config.metrics_listen,
                 "HOST:PORT of the Prometheus metrics endpoint (GET /metrics; port 0: any free one); default none");
  app.add_option("--log-level", config.log_level, "trace, debug, info, warn, error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}));
  CLI11_PARSE(app, argc, argv);

  spdlog::set_default_logger(spdlog::stderr_color_mt("meshae-server"));
  spdlog::set_level(spdlog::level::from_str(config.log_level));
  return Run(config);
}
