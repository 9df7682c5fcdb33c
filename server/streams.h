// The server-streaming reactors: the items of Interpolate and Combine (computed on the pool, then written one at a
// time) and WatchOperation's stream of operation states (one thread per watcher, bounded by WatcherSlots).
#pragma once

#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "core/service/training_jobs.h"
#include "meshae/v1/meshae.pb.h"
#include "server/call_setup.h"

namespace meshae::server {

// Computes every item of a stream (on the pool), or fails with the call's status.
using ItemCompute = std::function<absl::Status(const CancelCheck& cancel, std::vector<meshae::v1::DecodedItem>* items)>;

// Answers Interpolate / Combine: admission (auth, `check`), then `compute` on the pool, then the items in order.
grpc::ServerWriteReactor<meshae::v1::DecodedItem>* AnswerItemStream(const CallSetup& setup, const char* method,
                                                                    grpc::CallbackServerContext* context,
                                                                    const RequestCheck& check, ItemCompute compute);

// A bound on concurrent watchers (each holds a thread while it waits for changes).
class WatcherSlots {
 public:
  explicit WatcherSlots(int max_watchers) : max_(max_watchers) {}
  ~WatcherSlots();  // waits until every watcher has released its slot
  // ResourceExhausted naming the count when all are taken.
  absl::Status Acquire();
  void Release();

 private:
  const int max_;
  std::mutex mutex_;
  std::condition_variable idle_;
  int active_ = 0;
};

// Answers WatchOperation: admission (auth, an id that exists, a watcher slot), then every new state of the operation
// until it is done or the client goes.
grpc::ServerWriteReactor<meshae::v1::Operation>* AnswerWatch(const CallSetup& setup,
                                                             grpc::CallbackServerContext* context,
                                                             const std::string& id, TrainingJobs* jobs,
                                                             WatcherSlots* slots);

}  // namespace meshae::server
