#include "server/metrics.h"

#include <exception>
#include <iterator>
#include <map>
#include <utility>
#include <vector>

#include <prometheus/collectable.h>
#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>
#include <prometheus/text_serializer.h>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/service/training_jobs.h"
#include "core/spectral/operator_cache.h"
#include "core/store/model_store.h"
#include "server/metrics_http.h"
#include "server/worker_pool.h"

namespace meshae::server {
namespace {

using prometheus::ClientMetric;
using prometheus::MetricFamily;
using prometheus::MetricType;

// Seconds: from a cache-hit Encode (milliseconds) to a large mesh's first Encode (minutes).
const prometheus::Histogram::BucketBoundaries& LatencyBuckets() {
  static const auto* buckets = new prometheus::Histogram::BucketBoundaries{
      0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 25, 60, 120, 300};
  return *buckets;
}

ClientMetric Value(MetricType type, double value, std::vector<ClientMetric::Label> labels = {}) {
  ClientMetric m;
  m.label = std::move(labels);
  if (type == MetricType::Counter) {
    m.counter.value = value;
  } else {
    m.gauge.value = value;
  }
  return m;
}

MetricFamily Family(std::string name, std::string help, MetricType type, std::vector<ClientMetric> metrics) {
  return MetricFamily{std::move(name), std::move(help), type, std::move(metrics)};
}

// Everything read from its source at scrape time.
class LiveMetrics final : public prometheus::Collectable {
 public:
  explicit LiveMetrics(MetricsSources sources) : s_(sources) {}

  std::vector<MetricFamily> Collect() const override {
    std::vector<MetricFamily> out;
    AddPools(out);
    AddCache(out);
    AddStore(out);
    AddTraining(out);
    return out;
  }

 private:
  void AddPools(std::vector<MetricFamily>& out) const {
    std::vector<ClientMetric> queued, units, capacity, busy, workers;
    for (const auto& [name, pool] : {std::pair<const char*, const WorkerPool*>{"latent", s_.pool},
                                     {"train", s_.training_pool}}) {
      if (pool == nullptr) continue;
      const std::vector<ClientMetric::Label> labels = {{"pool", name}};
      queued.push_back(Value(MetricType::Gauge, pool->queued(), labels));
      units.push_back(Value(MetricType::Gauge, pool->queued_cost(), labels));
      capacity.push_back(Value(MetricType::Gauge, pool->max_queued(), labels));
      busy.push_back(Value(MetricType::Gauge, pool->running(), labels));
      workers.push_back(Value(MetricType::Gauge, pool->threads(), labels));
    }
    if (queued.empty()) return;
    out.push_back(Family("meshae_pool_queued_tasks", "Calls waiting for a worker", MetricType::Gauge, queued));
    out.push_back(Family("meshae_pool_queued_units", "Units of work waiting (a large mesh weighs several)",
                         MetricType::Gauge, units));
    out.push_back(Family("meshae_pool_capacity_units", "Units of work the queue takes beyond the running calls",
                         MetricType::Gauge, capacity));
    out.push_back(Family("meshae_pool_busy_workers", "Workers running a call", MetricType::Gauge, busy));
    out.push_back(Family("meshae_pool_workers", "Worker threads", MetricType::Gauge, workers));
  }

  void AddCache(std::vector<MetricFamily>& out) const {
    if (s_.cache == nullptr) return;
    const OperatorCacheStats st = s_.cache->stats();
    out.push_back(Family("meshae_operator_cache_hits_total", "Operator requests answered from the cache",
                         MetricType::Counter,
                         {Value(MetricType::Counter, st.memory_hits, {{"tier", "memory"}}),
                          Value(MetricType::Counter, st.disk_hits, {{"tier", "disk"}})}));
    out.push_back(Family("meshae_operator_cache_misses_total", "Operators computed (eigensolves)",
                         MetricType::Counter, {Value(MetricType::Counter, st.misses)}));
    out.push_back(Family("meshae_operator_cache_evictions_total", "Entries evicted from memory",
                         MetricType::Counter, {Value(MetricType::Counter, st.evictions)}));
    out.push_back(Family("meshae_operator_cache_bytes", "Memory held by cached operators", MetricType::Gauge,
                         {Value(MetricType::Gauge, static_cast<double>(st.memory_bytes))}));
    out.push_back(Family("meshae_operator_cache_entries", "Meshes whose operators are cached", MetricType::Gauge,
                         {Value(MetricType::Gauge, static_cast<double>(st.memory_entries))}));
  }

  void AddStore(std::vector<MetricFamily>& out) const {
    if (s_.store == nullptr) return;
    const auto models = s_.store->List();
    double versions = 0;
    for (const auto& m : models) versions += static_cast<double>(s_.store->Versions(m->manifest.name).size());
    out.push_back(Family("meshae_store_models", "Models served", MetricType::Gauge,
                         {Value(MetricType::Gauge, static_cast<double>(models.size()))}));
    out.push_back(Family("meshae_store_versions", "Versions loaded and served", MetricType::Gauge,
                         {Value(MetricType::Gauge, versions)}));
    out.push_back(Family("meshae_store_refused_versions", "Versions in the store that failed to load",
                         MetricType::Gauge,
                         {Value(MetricType::Gauge, static_cast<double>(s_.store->Refused().size()))}));
  }

  void AddTraining(std::vector<MetricFamily>& out) const {
    if (s_.jobs == nullptr) return;
    std::map<std::string, double> by_state;
    for (OperationState state : {OperationState::kPending, OperationState::kRunning, OperationState::kSucceeded,
                                 OperationState::kFailed, OperationState::kCancelled, OperationState::kInterrupted}) {
      by_state[OperationStateName(state)] = 0;
    }
    std::vector<ClientMetric> progress, epoch, loss, eta;
    for (const OperationStatus& op : s_.jobs->Snapshot()) {
      by_state[OperationStateName(op.state)] += 1;
      if (op.done()) continue;
      const std::vector<ClientMetric::Label> labels = {
          {"operation", op.id}, {"model", op.model_name}, {"stage", op.stage}};
      progress.push_back(Value(MetricType::Gauge,
                               op.total_steps > 0 ? static_cast<double>(op.step) / op.total_steps : 0, labels));
      if (op.epochs > 0) epoch.push_back(Value(MetricType::Gauge, op.epoch, labels));
      if (op.loss >= 0) loss.push_back(Value(MetricType::Gauge, op.loss, labels));
      if (op.eta_seconds >= 0) eta.push_back(Value(MetricType::Gauge, op.eta_seconds, labels));
    }
    std::vector<ClientMetric> states;
    for (const auto& [state, count] : by_state) states.push_back(Value(MetricType::Gauge, count, {{"state", state}}));
    out.push_back(Family("meshae_training_operations", "Training operations this server holds, by state",
                         MetricType::Gauge, states));
    out.push_back(Family("meshae_training_progress_ratio", "Steps done of the current stage", MetricType::Gauge,
                         progress));
    out.push_back(Family("meshae_training_epoch", "Epoch in progress (1-based)", MetricType::Gauge, epoch));
    out.push_back(Family("meshae_training_loss", "Running mean loss of the epoch", MetricType::Gauge, loss));
    out.push_back(Family("meshae_training_eta_seconds", "Estimated seconds left in the stage", MetricType::Gauge,
                         eta));
  }

  const MetricsSources s_;
};

}  // namespace

struct ServerMetrics::State {
  std::shared_ptr<prometheus::Registry> registry = std::make_shared<prometheus::Registry>();
  prometheus::Family<prometheus::Counter>* requests = nullptr;
  prometheus::Family<prometheus::Histogram>* latency = nullptr;
  std::shared_ptr<LiveMetrics> live;
  std::unique_ptr<MetricsHttpServer> http;  // last: stopped first, while what it renders still exists

  std::string Render() const {
    std::vector<MetricFamily> families = registry->Collect();
    std::vector<MetricFamily> live_families = live->Collect();
    families.insert(families.end(), std::make_move_iterator(live_families.begin()),
                    std::make_move_iterator(live_families.end()));
    return prometheus::TextSerializer().Serialize(families);
  }
};

absl::StatusOr<std::unique_ptr<ServerMetrics>> ServerMetrics::Start(const std::string& listen,
                                                                    MetricsSources sources) {
  auto state = std::make_unique<State>();
  state->requests = &prometheus::BuildCounter()
                         .Name("meshae_requests_total")
                         .Help("Calls answered, by method and gRPC status code")
                         .Register(*state->registry);
  state->latency = &prometheus::BuildHistogram()
                        .Name("meshae_request_duration_seconds")
                        .Help("Seconds from a call's arrival to its answer")
                        .Register(*state->registry);
  state->live = std::make_shared<LiveMetrics>(sources);
  const State* raw = state.get();
  MESHAE_ASSIGN_OR_RETURN(state->http, MetricsHttpServer::Start(listen, [raw] { return raw->Render(); }));
  const int port = state->http->port();
  return std::unique_ptr<ServerMetrics>(new ServerMetrics(std::move(state), port));
}

ServerMetrics::ServerMetrics(std::unique_ptr<State> state, int port) : state_(std::move(state)), port_(port) {}

ServerMetrics::~ServerMetrics() = default;

void ServerMetrics::CallEnded(const std::string& method, absl::StatusCode code, double seconds) const {
  // Family::Add finds the existing series for these labels (thread-safe).
  state_->requests->Add({{"method", method}, {"code", absl::StatusCodeToString(code)}}).Increment();
  state_->latency->Add({{"method", method}}, LatencyBuckets()).Observe(seconds);
}

}  // namespace meshae::server
