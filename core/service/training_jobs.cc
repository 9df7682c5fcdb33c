#include "core/service/training_jobs.h"

#include <exception>

#include <cmath>
#include <filesystem>
#include <random>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/file_util.h"
#include "core/common/status_macros.h"
#include "core/common/utc_time.h"
#include "core/data/dataset.h"
#include "core/service/model_trainer.h"

namespace meshae {
namespace {

double SecondsBetween(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// The bounds TrainAutoencoder would check later, checked before the job is queued (and a cap on epochs).
absl::Status CheckTrainingOptions(const AutoencoderTrainingOptions& o) {
  if (o.epochs < 1 || o.epochs > kMaxTrainingEpochs) {
    return absl::InvalidArgumentError(
        absl::StrCat("epochs: need 1 <= epochs <= ", kMaxTrainingEpochs, ", got ", o.epochs));
  }
  if (!(o.learning_rate > 0) || !std::isfinite(o.learning_rate)) {
    return absl::InvalidArgumentError(absl::StrCat("learning_rate: must be finite and > 0, got ", o.learning_rate));
  }
  if (o.lr_step_epochs < 0) {
    return absl::InvalidArgumentError(absl::StrCat("lr_step_epochs: must be >= 0, got ", o.lr_step_epochs));
  }
  if (!(o.lr_gamma > 0) || !std::isfinite(o.lr_gamma)) {
    return absl::InvalidArgumentError(absl::StrCat("lr_gamma: must be finite and > 0, got ", o.lr_gamma));
  }
  if (!(o.distance_loss_weight >= 0) || !std::isfinite(o.distance_loss_weight)) {
    return absl::InvalidArgumentError(
        absl::StrCat("distance_loss_weight: must be finite and >= 0, got ", o.distance_loss_weight));
  }
  if (!(o.beta1 >= 0 && o.beta1 < 1 && o.beta2 >= 0 && o.beta2 < 1)) {
    return absl::InvalidArgumentError("Adam betas must be in [0, 1)");
  }
  if (o.distance_loss_max_vertices < 2) {
    return absl::InvalidArgumentError("distance_loss_max_vertices: need at least 2");
  }
  if (o.checkpoint_every < 1) return absl::InvalidArgumentError("checkpoint_every: must be >= 1");
  if (o.resume && o.checkpoint_dir.empty()) return absl::InvalidArgumentError("resume needs a checkpoint directory");
  return absl::OkStatus();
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

absl::StatusOr<OperationStatus> TrainingJobs::Start(TrainSpec spec) {
  MESHAE_RETURN_IF_ERROR(CheckModelName(spec.model_name));
  if (spec.kind == kLinearKind) {
    if (spec.detail != "none" && spec.detail != "template") {
      return absl::InvalidArgumentError(absl::StrCat("detail '", spec.detail, "': expected none or template"));
    }
  } else if (spec.kind == kAutoencoderKind) {
    if (spec.detail != "none") {
      return absl::InvalidArgumentError(
          absl::StrCat("detail '", spec.detail, "': only linear models have a decoder detail"));
    }
    MESHAE_RETURN_IF_ERROR(CheckAutoencoderConfig(spec.autoencoder));
    MESHAE_RETURN_IF_ERROR(CheckTrainingOptions(spec.training));
  } else {
    return absl::InvalidArgumentError(absl::StrCat("model kind '", spec.kind,
                                                   "' cannot be trained by this server (supported: linear, "
                                                   "autoencoder)"));
  }
  if (spec.dataset_dir.empty()) return absl::InvalidArgumentError("no training data");
  if (spec.build.k1 < 1 || spec.build.k2 < 1 || spec.build.k2 > spec.build.k1 || spec.build.k1 > 512) {
    return absl::InvalidArgumentError(
        absl::StrCat("need 1 <= k2 <= k1 <= 512, got k1 = ", spec.build.k1, ", k2 = ", spec.build.k2));
  }
  auto job = std::make_shared<Job>();
  std::lock_guard<std::mutex> lock(mutex_);
  if (shutting_down_) return absl::UnavailableError("the server is shutting down");
  if (static_cast<int>(queue_.size()) >= options_.max_queued) {
    return absl::ResourceExhaustedError(
        absl::StrCat(queue_.size(), " training jobs are already queued (limit ", options_.max_queued, ")"));
  }
  std::random_device rd;
  job->status.id = absl::StrFormat("op-%d-%08x", next_id_++, rd());
  job->status.model_name = spec.model_name;
  job->status.stage = "queued";
  job->status.created_utc = UtcTimestamp();
  job->status.revision = 1;
  job->started = job->stage_started = std::chrono::steady_clock::now();
  job->spec = std::move(spec);
  jobs_[job->status.id] = job;
  queue_.push_back(job);
  changed_.notify_all();
  return job->status;
}

absl::StatusOr<OperationStatus> TrainingJobs::Get(const std::string& id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("no operation '", id, "'"));
  OperationStatus status = it->second->status;
  if (!status.done()) status.elapsed_seconds = SecondsBetween(it->second->started, std::chrono::steady_clock::now());
  return status;
}

absl::StatusOr<OperationStatus> TrainingJobs::Cancel(const std::string& id) {
  std::shared_ptr<Job> job;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = jobs_.find(id);
    if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("no operation '", id, "'"));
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

absl::StatusOr<OperationStatus> TrainingJobs::WaitForChange(const std::string& id, uint64_t after_revision,
                                                            std::chrono::milliseconds timeout) const {
  std::unique_lock<std::mutex> lock(mutex_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("no operation '", id, "'"));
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
  if (job->spec.remove_dataset_dir_when_done) {
    // A failure here costs only disk space; the job's result stands either way.
    (void)RemoveDirectoryRecursively(job->spec.dataset_dir);
  }
  if (status.ok()) return;  // RunStages finished the job
  const bool cancelled = status.code() == absl::StatusCode::kCancelled;
  Finish(job, cancelled ? OperationState::kCancelled : OperationState::kFailed, status, 0);
}

absl::Status TrainingJobs::RunStages(const std::shared_ptr<Job>& job) {
  const TrainSpec& spec = job->spec;
  MESHAE_ASSIGN_OR_RETURN(const Dataset dataset, LoadDataset(spec.dataset_dir));

  ModelTrainingSpec training;
  training.kind = spec.kind;
  training.detail = spec.detail;
  training.autoencoder = spec.autoencoder;
  training.training = spec.training;
  training.build = spec.build;
  training.dataset_label = spec.dataset_label;
  training.split = spec.split;
  const ModelTrainingCallback progress = [&](const ModelTrainingProgress& p) -> absl::Status {
    bool cancel = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      cancel = job->cancel_requested;
    }
    if (cancel) return absl::CancelledError("training cancelled");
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
  MESHAE_ASSIGN_OR_RETURN(TrainedModel trained, TrainModel(dataset, training, *cache_, progress));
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
  manifest.name = spec.model_name;
  MESHAE_ASSIGN_OR_RETURN(const std::shared_ptr<const StoredModel> published,
                          store_->Publish(std::move(manifest), trained.basis, trained.FileWriter()));
  Finish(job, OperationState::kSucceeded, absl::OkStatus(), published->manifest.version);
  return absl::OkStatus();
}

}  // namespace meshae
