// Train as a long-running job (docs/design.md section 9.3): a bounded queue of training jobs run one at a time on a
// dedicated thread, each with an observable status (stage, step, ETA, error), cancellable between steps, and
// publishing a new model version into the ModelStore only when it finishes; a failed or cancelled job changes
// nothing in the store. A request is resolved by ResolveTraining and trained by TrainModel
// (core/service/training_request.h, model_trainer.h), as `meshae-lab train` does.
//
// With a records directory (the server's <store>/.operations, core/service/operation_records.h) every operation
// is also recorded on disk: it outlives the process, a job the process did not finish (killed, or stopped by
// Shutdown) is reported INTERRUPTED, and a Start naming it in resume_operation continues it, from the last
// epoch checkpoint for a learned kind (checkpoints are written every epoch into the operation's files).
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
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/service/model_trainer.h"
#include "core/service/operation_records.h"
#include "core/service/operation_status.h"
#include "core/service/training_request.h"
#include "core/spectral/operator_cache.h"
#include "core/store/model_store.h"

namespace meshae {

// A Train job: where its data is and what to train (resolved and validated by Start, through ResolveTraining).
struct TrainJobRequest {
  std::string model_name;
  std::string dataset_dir;   // a dataset directory (the caller has confined it to where it may read)
  std::string dataset_description;  // how errors loading it name it ("server dataset 'x'"); empty: the directory
  TrainingRequest training;
  // Removed (recursively) when the job ends, or at once when Start refuses it: uploaded datasets written to a
  // temporary directory. With records, moved into the operation's files first, so an interrupted job keeps it.
  bool remove_dataset_dir_when_done = false;
  // Opaque to TrainingJobs: what the front end needs to make this request again on resumption (the server: its
  // TrainRequest without the uploaded meshes). Kept in the operation's record.
  std::string front_end_request;
  // Set: continue this INTERRUPTED operation (same id) instead of starting a new one. The front end rebuilds the
  // rest of the request from the record (Resumable); model_name may be left empty.
  std::string resume_operation;
};

struct TrainingJobsOptions {
  int max_queued = 8;          // pending jobs beyond the running one; more: ResourceExhausted
  int retained_finished = 64;  // finished operations kept in memory, oldest dropped first (records stay on disk)
  std::string records_dir;     // empty: operations live in memory only, and end with the process
  double record_every_seconds = 5;  // progress is written to the record at most this often (stage changes at once)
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
  // Refuses new jobs, stops every pending and running one, and waits for the worker to stop. With records they end
  // INTERRUPTED (resumable after a restart), without them CANCELLED.
  void Shutdown();

  // The record of an interrupted operation, for the front end to rebuild its request (front_end_request,
  // dataset_dir). NotFound for an unknown id; FailedPrecondition when it is not interrupted or there are no records.
  absl::StatusOr<OperationRecord> Resumable(const std::string& id);

  // The status of every operation this process holds in memory (pending, running, and the recently ended), for
  // the metrics.
  std::vector<OperationStatus> Snapshot() const;

  // What the records directory held at start: the operations found interrupted (empty without records).
  const std::vector<OperationRecord>& recovered() const { return recovered_; }

 private:
  struct Job {
    TrainJobRequest request;
    Dataset dataset;
    ModelTrainingSpec spec;  // resolved
    OperationStatus status;
    bool cancel_requested = false;
    bool interrupt_requested = false;  // Shutdown with records: end INTERRUPTED, keep the files
    bool new_record = false;           // Start created its record (removed again if Start refuses it)
    std::unique_ptr<OperationLease> lease;  // with records: this process owns the operation
    std::chrono::steady_clock::time_point started;
    std::chrono::steady_clock::time_point stage_started;
    std::chrono::steady_clock::time_point recorded;  // last record write
  };
  // Everything Start does before queueing: the id (new or resumed), the record, the dataset, the resolution.
  absl::Status Prepare(Job& job);
  // Start refused `job`: its dataset (when owned) and a record it created go.
  void Discard(Job& job);
  // Writes the job's record now (under mutex_).
  void RecordLocked(Job& job);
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
  // Cancel of an operation only on disk: an interrupted one is cancelled (its files freed).
  absl::StatusOr<OperationStatus> CancelRecorded(const std::string& id);
  static absl::Status InterruptedByShutdown(const Job& job);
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
  std::unique_ptr<OperationRecords> records_;
  std::vector<OperationRecord> recovered_;
  std::thread worker_;
};

}  // namespace meshae
