// What grpc.health.v1 answers (docs/design.md section 9.4), recomputed after every store scan:
//   "meshae.v1.Meshae"         SERVING while the server takes calls: the store is loaded and it is not draining.
//                              The Kubernetes probes ask this one, so a refused model never restarts a pod.
//   "meshae.v1.Meshae/<model>" SERVING when the newest version of <model> in the store is the one served;
//                              NOT_SERVING when that version was refused (an older one may still serve) or the model
//                              left the store.
//   ""                         the whole server: SERVING only when it takes calls and every model is SERVING, so a
//                              model that failed to load shows in a plain health check.
#pragma once

#include <map>
#include <mutex>
#include <set>
#include <string>

#include "core/store/model_store.h"

namespace grpc {
class HealthCheckServiceInterface;
}

namespace meshae::server {

inline constexpr char kServingHealthService[] = "meshae.v1.Meshae";

// The health service name of one model: "meshae.v1.Meshae/<model>".
std::string ModelHealthService(const std::string& model);

// Every health service name and whether it is SERVING, from the store's state and whether the server takes calls.
std::map<std::string, bool> HealthStatuses(const ModelStore& store, bool taking_calls);

// Sets HealthStatuses on gRPC's health service. Models that left the store stay known, as NOT_SERVING (the health
// service cannot forget a name). Thread-safe.
class HealthReporter {
 public:
  explicit HealthReporter(grpc::HealthCheckServiceInterface* health) : health_(health) {}
  void Update(const ModelStore& store, bool taking_calls);

 private:
  grpc::HealthCheckServiceInterface* const health_;
  std::mutex mutex_;
  std::set<std::string> known_;
};

}  // namespace meshae::server
