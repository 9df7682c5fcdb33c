#include "core/service/training_jobs.h"

#include <exception>
#include <random>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/file_util.h"
#include "core/common/quoted.h"
#include "core/common/status_macros.h"
#include "core/common/utc_time.h"
#include "core/data/dataset.h"

namespace meshae {
namespace {

double SecondsBetween(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

}  // namespace

const char* OperationStateName(OperationState state) {
  switch (state) {
    case OperationState::kPending: return "pending";
    case OperationState::kRunning: return "running";
    case OperationState::kSucceeded: return "succeeded";
    case OperationState::kFailed: return "failed";
    case OperationState::kCancelled: return "cancelled";
  }
  return "unknown";
}

TrainingJobs::TrainingJobs(ModelStore* store, OperatorCache* cache, TrainingJobsOptions options)
    : store_(store), cache_(cache), options_(options), worker_([this] { WorkerLoop(); }) {}

TrainingJobs::~TrainingJobs() { Shutdown(); }

absl::StatusOr<OperationStatus> TrainingJobs::Start(TrainJobRequest request) {
  auto job = std::make_shared<Job>();
  absl::Status resolved = CheckModelName(request.model_name);
  if (resolved.ok() && request.dataset_dir.empty()) resolved = absl::InvalidArgumentError("no training data");
  if (resolved.ok()) {
    absl::StatusOr<Dataset> dataset = LoadDataset(request.dataset_dir);
    if (dataset.ok()) {
      job->dataset = *std::move(dataset);
    } else {
      resolved = Annotate(dataset.status(), request.dataset_description.empty() ? request.dataset_dir
                                                                                : request.dataset_description);
    }
  }
  if (resolved.ok()) {
    absl::StatusOr<ModelTrainingSpec> spec = ResolveTraining(request.training, job->dataset);
    if (spec.ok()) job->spec = *std::move(spec); else resolved = spec.status();
  }
  job->request = std::move(request);
  absl::StatusOr<OperationStatus> queued = resolved.ok() ? Queue(job) : absl::StatusOr<OperationStatus>(resolved);
  if (!queued.ok()) RemoveOwnedDataset(*job);
  return queued;
}

void TrainingJobs::RemoveOwnedDataset(const Job& job) {
  // A failure here costs only disk space; the job's result stands either way.
  if (job.request.remove_dataset_dir_when_done) (void)RemoveDirectoryRecursively(job.request.dataset_dir);
}

absl::StatusOr<OperationStatus> TrainingJobs::Queue(std::shared_ptr<Job> job) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (shutting_down_) return absl::UnavailableError("the server is shutting down");
  if (static_cast<int>(queue_.size()) >= options_.max_queued) {
    return absl::ResourceExhaustedError(
        absl::StrCat(queue_.size(), " training jobs are already queued (limit ", options_.max_queued, ")"));
  }
  std::random_device rd;
  job->status.id = absl::StrFormat("op-%d-%08x", next_id_++, rd());
  job->status.model_name = job->request.model_name;
  job->status.stage = "queued";
  job->status.created_utc = UtcTimestamp();
  job->status.revision = 1;
  job->started = job->stage_started = std::chrono::steady_clock::now();
  jobs_[job->status.id] = job;
  queue_.push_back(job);
  changed_.notify_all();
  return job->status;
}

absl::StatusOr<OperationStatus> TrainingJobs::Get(const std::string& id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("no operation ", Quoted(id)));
  OperationStatus status = it->second->status;
  if (!status.done()) status.elapsed_seconds = SecondsBetween(it->second->started, std::chrono::steady_clock::now());
  return status;
}

absl::StatusOr<OperationStatus> TrainingJobs::Cancel(const std::string& id) {
  std::shared_ptr<Job> job;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = jobs_.find(id);
    if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("no operation ", Quoted(id)));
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
  RemoveOwnedDataset(*job);
  Finish(job, OperationState::kCancelled, absl::CancelledError("cancelled before it started"), 0);
  return Get(id);
}

absl::StatusOr<OperationStatus> TrainingJobs::WaitForChange(const std::string& id, uint64_t after_revision,
                                                            std::chrono::milliseconds timeout) const {
  std::unique_lock<std::mutex> lock(mutex_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("no operation ", Quoted(id)));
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
    for (auto& [id, job] : jobs_) job->cancel_requested = true;
    changed_.notify_all();
  }
  for (const auto& job : pending) {
    RemoveOwnedDataset(*job);
    Finish(job, OperationState::kCancelled, absl::CancelledError("the server shut down"), 0);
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
  change(job->status);
  ++job->status.revision;
  changed_.notify_all();
}

void TrainingJobs::Finish(const std::shared_ptr<Job>& job, OperationState state, absl::Status error,
                          int64_t version) {
  const auto now = std::chrono::steady_clock::now();
  Update(job, [&](OperationStatus& s) {
    s.state = state;
    s.stage = "done";
    s.error = std::move(error);
    s.result_version = version;
    s.eta_seconds = 0;
    s.elapsed_seconds = SecondsBetween(job->started, now);
  });
  std::lock_guard<std::mutex> lock(mutex_);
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
  RemoveOwnedDataset(*job);
  if (status.ok()) return;  // RunStages finished the job
  const bool cancelled = status.code() == absl::StatusCode::kCancelled;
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
      if (p.stage == "training") {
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
                          store_->Publish(std::move(manifest), trained.basis, trained.write_files));
  Finish(job, OperationState::kSucceeded, absl::OkStatus(), published->manifest.version);
  return absl::OkStatus();
}

}  // namespace meshae
