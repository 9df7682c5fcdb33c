// What every trainer reports while it runs and when it ends (the autoencoder's, core/model/autoencoder_training.h,
// and the matcher's, core/model/matcher_training.h), so that the pipeline (core/service/model_trainer.h) and its
// front ends show and stream one kind of progress.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "absl/status/status.h"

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
// The progress after a step of a run: the running mean of the epoch's losses, and an ETA from the mean step time
// of the run so far (one definition for every trainer).
inline TrainingProgress StepProgress(int epoch, int epochs, int64_t step, int64_t total_steps, double loss,
                                     double epoch_sum, int64_t epoch_steps, double learning_rate,
                                     double elapsed_seconds) {
  TrainingProgress p;
  p.epoch = epoch;
  p.epochs = epochs;
  p.step = step;
  p.total_steps = total_steps;
  p.loss = loss;
  p.epoch_loss = epoch_sum / static_cast<double>(epoch_steps);
  p.learning_rate = learning_rate;
  p.elapsed_seconds = elapsed_seconds;
  p.eta_seconds = elapsed_seconds / static_cast<double>(step) * static_cast<double>(total_steps - step);
  return p;
}

// Called after every step; a non-OK return stops training with that status (e.g. Cancelled).
using TrainingProgressCallback = std::function<absl::Status(const TrainingProgress&)>;

struct TrainingReport {
  int epochs_run = 0;           // in this call
  int resumed_from_epoch = 0;   // 0: from scratch
  std::vector<double> epoch_losses;  // mean loss of every epoch run in this call
  double seconds = 0;
  double seconds_per_step = 0;
};

}  // namespace meshae
