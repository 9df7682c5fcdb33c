// What every trainer reports while it runs and when it ends (the autoencoder's, core/model/autoencoder_training.h,
// and the matcher's, core/model/matcher_training.h), so that the pipeline (core/service/model_trainer.h) and its
// front ends show and stream one kind of progress.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/common/timer.h"

namespace meshae {

struct TrainingProgress {
  int epoch = 0;           // 1-based, the epoch in progress
  int epochs = 0;
  int64_t step = 0;        // 1-based over the whole training
  int64_t total_steps = 0;
  double loss = 0;         // this step's loss
  double epoch_loss = 0;   // running mean over the epoch so far
  double learning_rate = 0;
  double elapsed_seconds = 0;
  double eta_seconds = -1;
};
// Called after every step; a non-OK return stops training with that status (e.g. Cancelled).
using TrainingProgressCallback = std::function<absl::Status(const TrainingProgress&)>;

struct TrainingReport {
  int epochs_run = 0;           // in this call
  int resumed_from_epoch = 0;   // 0: from scratch
  std::vector<double> epoch_losses;  // mean loss of every epoch run in this call
  double seconds = 0;
  double seconds_per_step = 0;
  // Data-parallel runs (core/distributed/data_parallel.h): the ranks, the items every step took over all of them,
  // and this rank's wall time inside collectives (broadcast, gradient sums, barriers).
  int world_size = 1;
  int64_t items_per_step = 1;
  double communication_seconds = 0;
};

// The bookkeeping every trainer's loop does around its own step (one definition for the autoencoder's and the
// matcher's): step counts, the epoch's running mean loss, the progress callback with an ETA from the mean step
// time so far, the divergence check and the report's per-epoch losses.
class TrainingLoop {
 public:
  TrainingLoop(int epochs, int64_t total_steps, const TrainingProgressCallback& progress)
      : epochs_(epochs), total_steps_(total_steps), progress_(progress) {}

  void StartEpoch(int epoch, double learning_rate) {
    epoch_ = epoch;
    learning_rate_ = learning_rate;
    epoch_sum_ = 0;
    epoch_steps_ = 0;
  }
  // After a step with this loss: Internal naming `what` for a non-finite loss (training diverged); the callback's
  // status when it stops training.
  absl::Status RecordStep(double loss, const std::string& what) {
    if (!std::isfinite(loss)) {
      return absl::InternalError(absl::StrCat(what, " diverged: loss ", loss, " in epoch ", epoch_));
    }
    ++steps_;
    ++epoch_steps_;
    epoch_sum_ += loss;
    if (!progress_) return absl::OkStatus();
    TrainingProgress p;
    p.epoch = epoch_;
    p.epochs = epochs_;
    p.step = steps_;
    p.total_steps = total_steps_;
    p.loss = loss;
    p.epoch_loss = epoch_sum_ / static_cast<double>(epoch_steps_);
    p.learning_rate = learning_rate_;
    p.elapsed_seconds = watch_.Seconds();
    p.eta_seconds = p.elapsed_seconds / static_cast<double>(steps_) * static_cast<double>(total_steps_ - steps_);
    return progress_(p);
  }
  // The epoch's mean loss into the report.
  void EndEpoch(TrainingReport& report) const {
    report.epoch_losses.push_back(epoch_sum_ / static_cast<double>(std::max<int64_t>(1, epoch_steps_)));
    ++report.epochs_run;
  }
  // The run's time and time per step into the report.
  void Finish(TrainingReport& report) const {
    report.seconds = watch_.Seconds();
    report.seconds_per_step = steps_ > 0 ? report.seconds / static_cast<double>(steps_) : 0;
  }

 private:
  const int epochs_;
  const int64_t total_steps_;
  const TrainingProgressCallback& progress_;
  Stopwatch watch_;
  int epoch_ = 0;
  double learning_rate_ = 0;
  int64_t steps_ = 0, epoch_steps_ = 0;
  double epoch_sum_ = 0;
};

}  // namespace meshae
