// The server's metrics in the Prometheus text exposition format (prometheus-cpp's registry, metric types and text
// serializer), on their own HTTP port (--metrics-listen, docs/design.md section 9.6; the listener is
// server/metrics_http.h, which says why it is not prometheus-cpp's): a scraper needs neither the gRPC token nor TLS,
// and a scrape never waits behind the gRPC work.
//
//   meshae_requests_total{method, code}              counter, every call by its gRPC status code name
//   meshae_request_duration_seconds{method}          histogram, every call from arrival to answer
//   meshae_pool_queued_tasks{pool}, _queued_units, _capacity_units, _busy_workers, _workers
//                                                    gauges of the Encode pool ("latent") and Train's ("train")
//   meshae_operator_cache_hits_total{tier}, _misses_total, _evictions_total, _bytes, _entries
//   meshae_store_models, meshae_store_versions, meshae_store_refused_versions
//   meshae_training_operations{state}                operations this process holds, by state
//   meshae_training_progress_ratio{operation, model, stage}, meshae_training_epoch{...}, meshae_training_loss{...},
//   meshae_training_eta_seconds{...}                 each pending or running operation
//
// The gauges are read from their sources at each scrape, so they are never stale.
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "server/call_setup.h"

namespace meshae {
class ModelStore;
class OperatorCache;
class TrainingJobs;
}  // namespace meshae

namespace meshae::server {

class WorkerPool;

// Where the scrape-time gauges come from; any may be null (its metrics are then left out). Must outlive the
// ServerMetrics.
struct MetricsSources {
  const WorkerPool* pool = nullptr;
  const WorkerPool* training_pool = nullptr;
  const OperatorCache* cache = nullptr;
  const ModelStore* store = nullptr;
  const TrainingJobs* jobs = nullptr;
};

class ServerMetrics final : public CallObserver {
 public:
  // Serves GET /metrics on `listen` ("HOST:PORT"; port 0 picks a free one). Unavailable naming the address when it
  // cannot listen there.
  static absl::StatusOr<std::unique_ptr<ServerMetrics>> Start(const std::string& listen, MetricsSources sources);
  ~ServerMetrics() override;

  void CallEnded(const std::string& method, absl::StatusCode code, double seconds) const override;
  // The port it listens on.
  int port() const { return port_; }

 private:
  struct State;
  explicit ServerMetrics(std::unique_ptr<State> state, int port);
  std::unique_ptr<State> state_;
  int port_;
};

}  // namespace meshae::server
