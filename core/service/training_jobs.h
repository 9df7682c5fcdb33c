// Train as a long-running job (docs/design.md section 9): a bounded queue of training jobs run one at a time on a
// dedicated thread, each with an observable status (stage, step, ETA, error), cancellable between steps, and
// publishing a new model version into the ModelStore only when it finishes; a failed or cancelled job changes
// nothing in the store. A request is resolved by ResolveTraining and trained by TrainModel
// (core/service/training_request.h, model_trainer.h), as `meshae-lab train` does.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/service/model_trainer.h"
#include "core/service/training_request.h"
#include "core/spectral/operator_cache.h"
#include "core/store/model_store.h"

namespace meshae {

enum class OperationState { kPending, kRunning, kSucceeded, kFailed, kCancelled };
const char* OperationStateName(OperationState state);

struct OperationStatus {
  std::string id;
  std::string model_name;
  OperationState state = OperationState::kPending;
  // "queued", "load", "operators", "maps", "basis", "examples" and "training" (autoencoder), "publish", "done"
  std::string stage;
  int64_t step = 0;
  int64_t total_steps = 0;
  // Set in stage "training" (autoencoder) and kept through "publish" and "done"; 0 / -1 before it and for a
  // linear model.
  int epoch = 0;             // the epoch in progress (1-based) of `epochs`
  int epochs = 0;
  double loss = -1;          // the epoch's running mean loss
  double eta_seconds = -1;   // of the current stage; -1: unknown
  double elapsed_seconds = 0;
  absl::Status error;        // FAILED: why; CANCELLED: the cancellation
  int64_t result_version = 0;  // SUCCEEDED: the published version
  std::string created_utc;
  uint64_t revision = 0;     // increases on every change (WaitForChange)

  bool done() const {
    return state == OperationState::kSucceeded || state == OperationState::kFailed ||
           state == OperationState::kCancelled;
  }
};

// A Train job: where its data is and what to train (resolved and validated by Start, through ResolveTraining).
struct TrainJobRequest {
  std::string model_name;
  std::string dataset_dir;   // a dataset directory (the caller has confined it to where it may read)
  std::string dataset_description;  // how errors loading it name it ("server dataset 'x'"); empty: the directory
  TrainingRequest training;
  // Removed (recursively) when the job ends, or at once when Start refuses it: uploaded datasets written to a
  // temporary directory.
  bool remove_dataset_dir_when_done = false;
};

struct TrainingJobsOptions {
  int max_queued = 8;          // pending jobs beyond the running one; more: ResourceExhausted
  int retained_finished = 64;  // finished operations kept for GetOperation, oldest dropped first
};

class TrainingJobs {
 public:
  TrainingJobs(ModelStore* store, OperatorCache* cache, TrainingJobsOptions options = {});
  ~TrainingJobs();  // cancels every job and joins the worker
  TrainingJobs(const TrainingJobs&) = delete;
  TrainingJobs& operator=(const TrainingJobs&) = delete;

  // Loads the dataset and resolves the request (ResolveTraining), then queues the job: every refusal comes here,
  // before anything runs. InvalidArgument for a bad model name, no dataset directory, or what ResolveTraining
  // refuses; the dataset's load errors; ResourceExhausted when the queue is full; Unavailable after Shutdown.
  absl::StatusOr<OperationStatus> Start(TrainJobRequest request);
  absl::StatusOr<OperationStatus> Get(const std::string& id) const;  // NotFound naming the id
  // Requests cancellation: a pending job ends at once, a running one at its next step. Returns the status then.
  absl::StatusOr<OperationStatus> Cancel(const std::string& id);
  // Blocks until the operation's revision exceeds `after_revision`, it is done, or `timeout` passes; returns its
  // status then.
  absl::StatusOr<OperationStatus> WaitForChange(const std::string& id, uint64_t after_revision,
                                                std::chrono::milliseconds timeout) const;
  // Refuses new jobs, cancels every pending and running one, and waits for the worker to stop.
  void Shutdown();

 private:
  struct Job {
    TrainJobRequest request;
    Dataset dataset;
    ModelTrainingSpec spec;  // resolved
    OperationStatus status;
    bool cancel_requested = false;
    std::chrono::steady_clock::time_point started;
    std::chrono::steady_clock::time_point stage_started;
  };
  void WorkerLoop();
  void Run(const std::shared_ptr<Job>& job);
  absl::Status RunStages(const std::shared_ptr<Job>& job);
  absl::StatusOr<OperationStatus> Queue(std::shared_ptr<Job> job);
  // Removes the job's dataset directory when it owns it (an upload): when it ends, however it ends.
  static void RemoveOwnedDataset(const Job& job);
  // The pipeline's progress callback for `job`: stops it when cancelled, else records the stage, step and ETA.
  ModelTrainingCallback ProgressOf(const std::shared_ptr<Job>& job);
  void Update(const std::shared_ptr<Job>& job, const std::function<void(OperationStatus&)>& change);
  void Finish(const std::shared_ptr<Job>& job, OperationState state, absl::Status error, int64_t version);
  void DropOldFinished();

  ModelStore* store_;
  OperatorCache* cache_;
  const TrainingJobsOptions options_;
  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;
  std::map<std::string, std::shared_ptr<Job>> jobs_;
  std::deque<std::shared_ptr<Job>> queue_;
  std::deque<std::string> finished_order_;
  bool shutting_down_ = false;
  uint64_t next_id_ = 1;
  std::thread worker_;
};

}  // namespace meshae
