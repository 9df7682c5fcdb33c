// The observable state of a training operation: what GetOperation and WatchOperation report and what an operation's
// record on disk keeps (core/service/operation_records.h).
#pragma once

#include <cstdint>
#include <string>

#include "absl/status/status.h"

namespace meshae {

// kInterrupted: the process running it stopped (crash, kill, restart) before it ended; a Train naming it in
// resume_operation continues it from its last checkpoint. Done, like the other end states, until resumed.
enum class OperationState { kPending, kRunning, kSucceeded, kFailed, kCancelled, kInterrupted };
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
  absl::Status error;        // FAILED: why; CANCELLED: the cancellation; INTERRUPTED: what stopped and how to resume
  int64_t result_version = 0;  // SUCCEEDED: the published version
  std::string created_utc;
  uint64_t revision = 0;     // increases on every change (WaitForChange)
  int resumptions = 0;       // how many times it was resumed after an interruption

  bool done() const {
    return state == OperationState::kSucceeded || state == OperationState::kFailed ||
           state == OperationState::kCancelled || state == OperationState::kInterrupted;
  }
};

}  // namespace meshae
