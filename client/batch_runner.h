// Batch mode's scheduler: many independent, idempotent calls (one per input) with a concurrency that adapts to the
// server's back-pressure (issue 21). The `meshae batch` commands are a thin layer over RunBatch.
//
// The in-flight limit starts at max_in_flight. A refused attempt (RetryReasonOf with Idempotency::kIdempotent: the
// server's busy refusal or UNAVAILABLE) does not fail its input: the input goes back to the queue, to be sent again
// after its own backoff, and the limit is multiplied by decrease_factor (at least 1). Each success adds 1 / limit
// to it (about +1 per limit successes), never above max_in_flight: additive increase, multiplicative decrease,
// as TCP does with its window. An input fails only for an answer that is not retryable, or when its retry time
// (RetryOptions::max_retry_time, counted from its first refusal) or its attempts are used up.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>

#include "absl/status/status.h"
#include "client/retry_policy.h"

namespace meshae::client {

// The additive-increase, multiplicative-decrease limit alone (no threads), for RunBatch and its tests.
class AdaptiveConcurrency {
 public:
  AdaptiveConcurrency(int max_limit, double decrease_factor);

  int limit() const;  // the whole part of the current limit, in 1 .. max_limit
  int max_limit() const { return max_limit_; }
  int lowest_limit() const { return lowest_; }

  // Call when an attempt is sent; pass the ticket back to OnRefused.
  uint64_t OnSent() { return sent_++; }
  void OnSucceeded();
  // Decreases the limit unless the refused attempt was sent before the last decrease: the attempts sent together
  // under the old limit are usually refused together, and one overload should cost one decrease, not one per
  // refused attempt. Returns whether it decreased.
  bool OnRefused(uint64_t ticket);

 private:
  int max_limit_;
  double decrease_factor_;
  double limit_;
  int lowest_;
  uint64_t sent_ = 0;
  uint64_t sent_before_last_decrease_ = 0;  // tickets below this were sent under an older limit
};

struct BatchRunOptions {
  int max_in_flight = 8;          // the starting and the highest in-flight limit (`--jobs`)
  RetryOptions retry;             // per input: the waits between its attempts and its retry time
  double decrease_factor = 0.5;   // the limit after a refusal, as a fraction of the limit before
  uint64_t seed = 0;              // the jitter's seed; 0: random
};

struct BatchRunStats {
  size_t finished = 0;
  size_t succeeded = 0;
  size_t failed = 0;
  int64_t retries = 0;               // attempts refused and sent again, over all inputs
  int64_t busy_refusals = 0;         // refused attempts by reason (retried or not)
  int64_t unavailable_refusals = 0;
  int limit = 0;                     // the in-flight limit now (at the end: where it settled)
  int lowest_limit = 0;
  int max_in_flight = 0;
};

struct BatchItemOutcome {
  size_t index = 0;
  absl::Status status;  // the last attempt's (with "gave up after ..." when retries ran out)
  int attempts = 0;
};

struct BatchCallbacks {
  // Required: one attempt at input `index`. It may be called again for the same index after a refusal (never two
  // at once for one index), from any of the worker threads.
  std::function<absl::Status(size_t index)> attempt;
  // Optional: an input is done (succeeded or failed for good), with the counts so far.
  std::function<void(const BatchItemOutcome&, const BatchRunStats&)> on_finished;
  // Optional: an input was refused and will be sent again after wait.wait.
  std::function<void(size_t index, const RetryWait& wait, const BatchRunStats&)> on_retry;
};

// Runs every input 0 .. count - 1 to its end on min(max_in_flight, count) threads and returns the counts. The
// callbacks run on the worker threads, one at a time (never concurrently with each other).
BatchRunStats RunBatch(size_t count, const BatchRunOptions& options, const BatchCallbacks& callbacks);

}  // namespace meshae::client
