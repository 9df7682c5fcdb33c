#include "server/health_reporter.h"

#include <algorithm>

#include <grpcpp/health_check_service_interface.h>

namespace meshae::server {

std::string ModelHealthService(const std::string& model) { return std::string(kServingHealthService) + "/" + model; }

std::map<std::string, bool> HealthStatuses(const ModelStore& store, bool taking_calls) {
  // Newest version on disk of each model: loaded ones and refused ones (Refused lists only versions still there).
  std::map<std::string, int64_t> newest_loaded;
  for (const auto& model : store.List()) newest_loaded[model->manifest.name] = model->manifest.version;
  std::map<std::string, int64_t> newest_refused;
  for (const RefusedVersion& r : store.Refused()) {
    int64_t& v = newest_refused[r.name];
    v = std::max(v, r.version);
  }
  std::map<std::string, bool> statuses;
  bool every_model_serving = true;
  for (const auto& [name, version] : newest_loaded) statuses[ModelHealthService(name)] = taking_calls;
  for (const auto& [name, refused] : newest_refused) {
    const auto loaded = newest_loaded.find(name);
    if (loaded == newest_loaded.end() || loaded->second < refused) {
      statuses[ModelHealthService(name)] = false;
      every_model_serving = false;
    }
  }
  statuses[kServingHealthService] = taking_calls;
  statuses[""] = taking_calls && every_model_serving;
  return statuses;
}

void HealthReporter::Update(const ModelStore& store, bool taking_calls) {
  if (health_ == nullptr) return;
  const std::map<std::string, bool> statuses = HealthStatuses(store, taking_calls);
  std::lock_guard<std::mutex> lock(mutex_);
  for (const std::string& name : known_) {
    if (!statuses.count(name)) health_->SetServingStatus(name, false);
  }
  for (const auto& [name, serving] : statuses) {
    health_->SetServingStatus(name, serving);
    known_.insert(name);
  }
}

}  // namespace meshae::server
