#include "core/service/training_jobs.h"

#include <cstdio>
#include <exception>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/file_util.h"
#include "core/common/quoted.h"
#include "core/common/status_macros.h"
#include "core/common/utc_time.h"
#include "core/data/dataset.h"
#include "core/service/model_kinds.h"
#include "spdlog/spdlog.h"

namespace meshae {
namespace {

double SecondsBetween(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

}  // namespace

TrainingJobs::TrainingJobs(ModelStore* store, OperatorCache* cache, TrainingJobsOptions options)
    : store_(store), cache_(cache), options_(options) {
  if (!options_.records_dir.empty()) {
    absl::StatusOr<std::unique_ptr<OperationRecords>> records = OperationRecords::Open(options_.records_dir);
    if (records.ok()) {
      records_ = *std::move(records);
      recovered_ = records_->Recover();
    } else {
      // Training still works, only without surviving a restart: worth a loud log, not a refusal to serve.
      spdlog::error("operations will not survive a restart: {}", records.status().ToString());
    }
  }
  worker_ = std::thread([this] { WorkerLoop(); });
}

TrainingJobs::~TrainingJobs() { Shutdown(); }

absl::StatusOr<OperationStatus> TrainingJobs::Start(TrainJobRequest request) {
  auto job = std::make_shared<Job>();
  job->request = std::move(request);
  absl::Status prepared = Prepare(*job);
  absl::StatusOr<OperationStatus> queued = prepared.ok() ? Queue(job) : absl::StatusOr<OperationStatus>(prepared);
  if (!queued.ok()) Discard(*job);
  return queued;
}

absl::Status TrainingJobs::Prepare(Job& job) {
  TrainJobRequest& r = job.request;
  if (!r.resume_operation.empty()) {
    if (records_ == nullptr) {
      return absl::FailedPreconditionError("this server keeps no operation records, so there is nothing to resume");
    }
    MESHAE_ASSIGN_OR_RETURN(auto claimed, records_->ClaimInterrupted(r.resume_operation));
    job.lease = std::move(claimed.first);
    job.status = claimed.second.status;
    if (!r.model_name.empty() && r.model_name != job.status.model_name) {
      return absl::InvalidArgumentError(absl::StrCat("operation ", job.status.id, " trains model ",
                                                     Quoted(job.status.model_name), ", not ", Quoted(r.model_name)));
    }
    r.model_name = job.status.model_name;
    ++job.status.resumptions;
  } else {
    MESHAE_RETURN_IF_ERROR(CheckModelName(r.model_name));
    if (r.dataset_dir.empty()) return absl::InvalidArgumentError("no training data");
    job.status = OperationStatus{};
    job.status.id = OperationRecords::NewId();
    job.status.model_name = r.model_name;
    job.status.created_utc = UtcTimestamp();
    if (records_ != nullptr) {
      MESHAE_ASSIGN_OR_RETURN(job.lease, records_->Create(job.status.id));
      job.new_record = true;
      if (r.remove_dataset_dir_when_done) {
        // An upload moves into the operation's own files (same file system: the store), so that an interrupted
        // job still has it; a failed rename leaves it where it is, resumable only while this process lives.
        const std::string kept = records_->FilesDirectory(job.status.id) + "/dataset";
        if (std::rename(r.dataset_dir.c_str(), kept.c_str()) == 0) r.dataset_dir = kept;
      }
    }
  }
  absl::StatusOr<Dataset> dataset = LoadDataset(r.dataset_dir);
  if (!dataset.ok()) {
    return Annotate(dataset.status(), r.dataset_description.empty() ? r.dataset_dir : r.dataset_description);
  }
  job.dataset = *std::move(dataset);
  MESHAE_ASSIGN_OR_RETURN(job.spec, ResolveTraining(r.training, job.dataset));
  if (records_ != nullptr && (KindInfo(job.spec.kind).learned || job.spec.train_matcher)) {
    // Every epoch, so that an interruption loses at most one; resumption reads the newest.
    job.spec.training.checkpoint_dir = records_->FilesDirectory(job.status.id) + "/checkpoints";
    job.spec.training.checkpoint_every = 1;
    job.spec.training.resume = true;
  }
  if (records_ != nullptr && KindInfo(job.spec.kind).matcher_options) {
    job.spec.matcher_training.checkpoint_dir = records_->FilesDirectory(job.status.id) + "/checkpoints";
    job.spec.matcher_training.checkpoint_every = 1;
    job.spec.matcher_training.resume = true;
  }
  return absl::OkStatus();
}

void TrainingJobs::Discard(Job& job) {
  if (job.new_record) {
    records_->Remove(job.status.id);  // with the dataset moved into its files
  } else if (job.lease == nullptr || records_ == nullptr) {
    RemoveOwnedDataset(job);
  }
  job.lease.reset();  // a refused resumption leaves the operation interrupted, as it was
}

void TrainingJobs::RemoveOwnedDataset(const Job& job) {
  // A failure here costs only disk space; the job's result stands either way.
  if (job.request.remove_dataset_dir_when_done) (void)RemoveDirectoryRecursively(job.request.dataset_dir);
}

void TrainingJobs::RecordLocked(Job& job) {
  if (records_ == nullptr || job.lease == nullptr) return;
  OperationRecord record;
  record.status = job.status;
  record.dataset_dir = job.request.dataset_dir;
  record.dataset_description = job.request.dataset_description;
  record.owns_dataset = job.request.remove_dataset_dir_when_done;
  record.front_end_request = job.request.front_end_request;
  if (absl::Status s = records_->Write(record); !s.ok()) {
    spdlog::warn("cannot record operation {}: {}", job.status.id, s.ToString());
  }
  job.recorded = std::chrono::steady_clock::now();
}

absl::StatusOr<OperationRecord> TrainingJobs::Resumable(const std::string& id) {
  if (records_ == nullptr) {
    return absl::FailedPreconditionError("this server keeps no operation records, so there is nothing to resume");
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = jobs_.find(id);
    if (it != jobs_.end() && it->second->status.state != OperationState::kInterrupted) {
      return absl::FailedPreconditionError(absl::StrCat("operation ", id, " is ",
                                                        OperationStateName(it->second->status.state),
                                                        "; only an interrupted operation can be resumed"));
    }
  }
  MESHAE_ASSIGN_OR_RETURN(OperationRecord record, records_->Read(id));
  if (record.status.state != OperationState::kInterrupted) {
    return absl::FailedPreconditionError(absl::StrCat("operation ", id, " is ", OperationStateName(record.status.state),
                                                      "; only an interrupted operation can be resumed"));
  }
  return record;
}

absl::StatusOr<OperationStatus> TrainingJobs::Queue(std::shared_ptr<Job> job) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (shutting_down_) return absl::UnavailableError("the server is shutting down");
  if (static_cast<int>(queue_.size()) >= options_.max_queued) {
    return absl::ResourceExhaustedError(
        absl::StrCat(queue_.size(), " training jobs are already queued (limit ", options_.max_queued, ")"));
  }
  job->status.state = OperationState::kPending;
  job->status.stage = "queued";
  job->status.error = absl::OkStatus();
  job->status.eta_seconds = -1;
  ++job->status.revision;
  job->started = job->stage_started = std::chrono::steady_clock::now();
  RecordLocked(*job);
  jobs_[job->status.id] = job;
  // A resumed operation may still be among the finished ones kept in memory.
  finished_order_.erase(std::remove(finished_order_.begin(), finished_order_.end(), job->status.id),
                        finished_order_.end());
  queue_.push_back(job);
  changed_.notify_all();
  return job->status;
}

absl::StatusOr<OperationStatus> TrainingJobs::Get(const std::string& id) const {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = jobs_.find(id);
    if (it != jobs_.end()) {
      OperationStatus status = it->second->status;
      if (!status.done()) {
        status.elapsed_seconds = SecondsBetween(it->second->started, std::chrono::steady_clock::now());
      }
      return status;
    }
  }
  // Not this process's: an operation of an earlier run (or of another server on the same store).
  if (records_ != nullptr) {
    absl::StatusOr<OperationRecord> record = records_->Read(id);
    if (record.ok()) return record->status;
    if (!absl::IsNotFound(record.status())) return record.status();
  }
  return absl::NotFoundError(absl::StrCat("no operation ", Quoted(id)));
}

std::vector<OperationStatus> TrainingJobs::Snapshot() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<OperationStatus> out;
  out.reserve(jobs_.size());
  for (const auto& [id, job] : jobs_) out.push_back(job->status);
  return out;
}

absl::StatusOr<OperationStatus> TrainingJobs::Cancel(const std::string& id) {
  std::shared_ptr<Job> job;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = jobs_.find(id);
    if (it == jobs_.end()) return CancelRecorded(id);
    job = it->second;
    if (job->status.done()) return job->status;
    job->cancel_requested = true;
    if (job->status.state == OperationState::kPending) {
      for (auto q = queue_.begin(); q != queue_.end(); ++q) {
        if (*q == job) {
          queue_.erase(q);
          break;
        }
      }
    } else {
      return job->status;  // the running job notices at its next step
    }
  }
  Finish(job, OperationState::kCancelled, absl::CancelledError("cancelled before it started"), 0);
  return Get(id);
}

absl::StatusOr<OperationStatus> TrainingJobs::CancelRecorded(const std::string& id) {
  if (records_ == nullptr) return absl::NotFoundError(absl::StrCat("no operation ", Quoted(id)));
  MESHAE_ASSIGN_OR_RETURN(OperationRecord record, records_->Read(id));
  if (record.status.state != OperationState::kInterrupted) {
    if (record.status.done()) return record.status;
    return absl::FailedPreconditionError(absl::StrCat("operation ", id, " runs on another server (", record.owner,
                                                      "); cancel it there"));
  }
  // An interrupted operation: cancelling it gives up its resumption and frees its files.
  MESHAE_ASSIGN_OR_RETURN(auto claimed, records_->ClaimInterrupted(id));
  OperationRecord& r = claimed.second;
  r.status.state = OperationState::kCancelled;
  r.status.error = absl::CancelledError("cancelled after it was interrupted");
  ++r.status.revision;
  records_->RemoveFiles(id);
  MESHAE_RETURN_IF_ERROR(records_->Write(r));
  records_->RemoveLock(id);
  return r.status;
}

absl::StatusOr<OperationStatus> TrainingJobs::WaitForChange(const std::string& id, uint64_t after_revision,
                                                            std::chrono::milliseconds timeout) const {
  std::unique_lock<std::mutex> lock(mutex_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) {
    lock.unlock();
    // A recorded operation of another process: polled, since its changes reach this one only through the file.
    const auto give_up = std::chrono::steady_clock::now() + timeout;
    while (true) {
      MESHAE_ASSIGN_OR_RETURN(OperationStatus status, Get(id));
      if (status.done() || status.revision > after_revision || std::chrono::steady_clock::now() >= give_up) {
        return status;
      }
      std::this_thread::sleep_for(std::min<std::chrono::steady_clock::duration>(
          std::chrono::milliseconds(500), give_up - std::chrono::steady_clock::now()));
    }
  }
  std::shared_ptr<Job> job = it->second;
  changed_.wait_for(lock, timeout, [&] { return job->status.revision > after_revision || job->status.done(); });
  OperationStatus status = job->status;
  if (!status.done()) status.elapsed_seconds = SecondsBetween(job->started, std::chrono::steady_clock::now());
  return status;
}

void TrainingJobs::Shutdown() {
  std::deque<std::shared_ptr<Job>> pending;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (shutting_down_ && !worker_.joinable()) return;
    shutting_down_ = true;
    pending.swap(queue_);
    for (auto& [id, job] : jobs_) {
      job->cancel_requested = true;
      job->interrupt_requested = job->lease != nullptr;
    }
    changed_.notify_all();
  }
  for (const auto& job : pending) {
    if (job->interrupt_requested) {
      Finish(job, OperationState::kInterrupted, InterruptedByShutdown(*job), 0);
    } else {
      Finish(job, OperationState::kCancelled, absl::CancelledError("the server shut down"), 0);
    }
  }
  if (worker_.joinable()) worker_.join();
}

void TrainingJobs::WorkerLoop() {
  while (true) {
    std::shared_ptr<Job> job;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      changed_.wait(lock, [&] { return shutting_down_ || !queue_.empty(); });
      if (queue_.empty()) return;  // shutting down
      job = queue_.front();
      queue_.pop_front();
    }
    Run(job);
  }
}

void TrainingJobs::Update(const std::shared_ptr<Job>& job, const std::function<void(OperationStatus&)>& change) {
  std::lock_guard<std::mutex> lock(mutex_);
  const OperationState state = job->status.state;
  const std::string stage = job->status.stage;
  change(job->status);
  ++job->status.revision;
  // The record follows every change of state or stage at once, and the progress within a stage at a bounded rate.
  if (job->status.state != state || job->status.stage != stage ||
      SecondsBetween(job->recorded, std::chrono::steady_clock::now()) >= options_.record_every_seconds) {
    RecordLocked(*job);
  }
  changed_.notify_all();
}

absl::Status TrainingJobs::InterruptedByShutdown(const Job& job) {
  return absl::AbortedError(absl::StrCat("interrupted by the server's shutdown in stage ", job.status.stage,
                                         "; Train with resume_operation ", job.status.id,
                                         " continues it from its last checkpoint"));
}

void TrainingJobs::Finish(const std::shared_ptr<Job>& job, OperationState state, absl::Status error,
                          int64_t version) {
  const auto now = std::chrono::steady_clock::now();
  // An interrupted job keeps its data and checkpoints for its resumption; an ended one needs them no more, and they
  // go before anyone can see it ended.
  if (state != OperationState::kInterrupted) {
    RemoveOwnedDataset(*job);
    if (records_ != nullptr && job->lease != nullptr) records_->RemoveFiles(job->status.id);
  }
  Update(job, [&](OperationStatus& s) {
    s.state = state;
    s.stage = "done";
    s.error = std::move(error);
    s.result_version = version;
    s.eta_seconds = 0;
    s.elapsed_seconds = SecondsBetween(job->started, now);
  });
  // The lock goes after the record says it ended, so that no reader takes the job for an abandoned one.
  if (records_ != nullptr && job->lease != nullptr && state != OperationState::kInterrupted) {
    records_->RemoveLock(job->status.id);
  }
  std::lock_guard<std::mutex> lock(mutex_);
  job->lease.reset();
  finished_order_.push_back(job->status.id);
  DropOldFinished();
}

void TrainingJobs::DropOldFinished() {
  while (static_cast<int>(finished_order_.size()) > options_.retained_finished) {
    jobs_.erase(finished_order_.front());
    finished_order_.pop_front();
  }
}

void TrainingJobs::Run(const std::shared_ptr<Job>& job) {
  Update(job, [&](OperationStatus& s) {
    s.state = OperationState::kRunning;
    s.stage = "load";
  });
  // Nothing a job does may take the server down: LibTorch, Eigen and allocation failures become a failed job.
  absl::Status status;
  try {
    status = RunStages(job);
  } catch (const std::exception& e) {
    status = absl::InternalError(absl::StrCat("training failed: ", e.what()));
  }
  const bool cancelled = status.code() == absl::StatusCode::kCancelled;
  bool interrupted;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    interrupted = cancelled && job->interrupt_requested;
  }
  if (status.ok()) return;  // RunStages finished the job
  if (interrupted) {
    Finish(job, OperationState::kInterrupted, InterruptedByShutdown(*job), 0);
    return;
  }
  Finish(job, cancelled ? OperationState::kCancelled : OperationState::kFailed, status, 0);
}

ModelTrainingCallback TrainingJobs::ProgressOf(const std::shared_ptr<Job>& job) {
  return [this, job](const ModelTrainingProgress& p) -> absl::Status {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (job->cancel_requested) return absl::CancelledError("training cancelled");
    }
    const auto now = std::chrono::steady_clock::now();
    Update(job, [&](OperationStatus& s) {
      if (s.stage != p.stage) job->stage_started = now;
      s.stage = p.stage;
      s.step = p.step;
      s.total_steps = p.total;
      s.elapsed_seconds = SecondsBetween(job->started, now);
      if (p.epochs > 0) {  // "training" and "matcher-training"
        // Called after each step: the trainer's own ETA and the epoch's running mean loss.
        s.epoch = p.epoch;
        s.epochs = p.epochs;
        s.loss = p.epoch_loss;
        s.eta_seconds = p.eta_seconds;
      } else {
        // Called before each step: the steps done so far give the rate.
        s.epoch = s.epochs = 0;
        s.loss = -1;
        const double in_stage = SecondsBetween(job->stage_started, now);
        s.eta_seconds = p.step > 1 ? in_stage / (p.step - 1) * (p.total - p.step + 1) : -1;
      }
    });
    return absl::OkStatus();
  };
}

absl::Status TrainingJobs::RunStages(const std::shared_ptr<Job>& job) {
  MESHAE_ASSIGN_OR_RETURN(TrainedModel trained, TrainModel(job->dataset, job->spec, *cache_, ProgressOf(job)));
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (job->cancel_requested) return absl::CancelledError("training cancelled");
  }
  Update(job, [&](OperationStatus& s) {
    s.stage = "publish";
    s.step = s.total_steps = 1;
    s.eta_seconds = -1;
  });
  ModelManifest manifest = trained.manifest;
  manifest.name = job->request.model_name;
  MESHAE_ASSIGN_OR_RETURN(const std::shared_ptr<const StoredModel> published,
                          store_->Publish(std::move(manifest), trained.basis_or_null(), trained.write_files));
  Finish(job, OperationState::kSucceeded, absl::OkStatus(), published->manifest.version);
  return absl::OkStatus();
}

}  // namespace meshae
