// When the client sends a refused call again, and how long it waits first (issue 21, "Reliability under faults").
//
// Retryable (RetryReasonOf) are only the answers that say the server did not do the call:
//
//  - The server's busy refusal: RESOURCE_EXHAUSTED with the server's queue-full message. The server sends no retry
//    hint (no trailing metadata such as grpc-retry-pushback-ms), only the code and the message, and it also uses
//    RESOURCE_EXHAUSTED for caps (a mesh or a message over a size limit), which a retry cannot fix. So the message
//    tells them apart. The busy refusals are:
//      "server busy: N requests queued"                server/call_setup.cc BusyError (a worker pool's queue full,
//                                                      Train's own pool included)
//      "server busy: N operations are being watched"   server/streams.cc (every WatchOperation slot taken)
//      "N training jobs are already queued (limit M)"  core/service/training_jobs.cc (the training queue full)
//    A cap names what is over which limit instead ("mesh: Draco stream of N bytes is over the cap of M", "invalid
//    mesh: too many vertices ...", gRPC's own "Received message larger than max (N vs. M)", the client's "Encode
//    request is N bytes, over the max message size"). None of these starts with "server busy" or says "already
//    queued".
//
//  - UNAVAILABLE (a server restarting, a connection refused). For an idempotent call, any UNAVAILABLE. A call that
//    is not idempotent (Train: a second accepted Train is a second training job) only when the answer proves the
//    server never took the request: the connection was never made (gRPC's "failed to connect to all addresses",
//    "Connection refused", "DNS resolution failed") or the server refused it while shutting down ("the server is
//    shutting down": sent before the job is queued). An UNAVAILABLE after the request went out (a connection reset,
//    "Socket closed", a GOAWAY) may come after the server started the job, so it is not retried.
//
// Waits: exponential backoff with full jitter. The n-th wait (0-based) is uniform in
// [0, min(max_backoff, initial_backoff * multiplier^n)]: clients refused at the same moment spread out instead of
// coming back together and being refused together again.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <thread>
#include <type_traits>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace meshae::client {

using RetryClock = std::chrono::steady_clock;

struct RetryOptions {
  std::chrono::milliseconds initial_backoff{100};  // the ceiling of the first wait
  double backoff_multiplier = 2;                   // the ceiling grows by this per retry
  std::chrono::milliseconds max_backoff{5000};     // and never passes this
  // Retries stop when the next wait would end later than this after the first refused attempt. 0: never retry.
  std::chrono::milliseconds max_retry_time{120000};
  int max_attempts = 0;  // attempts in all, the first one included; 0: only max_retry_time bounds them

  static RetryOptions Disabled() {
    RetryOptions options;
    options.max_retry_time = std::chrono::milliseconds(0);
    return options;
  }
};

enum class Idempotency {
  kIdempotent,     // sending it twice does no harm (Encode, Decode, Match, the reads)
  kNotIdempotent,  // a second accepted call is a second action (Train)
};

enum class RetryReason {
  kNone,         // not retryable: the answer stands
  kServerBusy,   // the server's queue was full: nothing was done
  kUnavailable,  // no server took the call (see the header comment for a call that is not idempotent)
};

// RESOURCE_EXHAUSTED with one of the server's queue-full messages (the header comment lists them).
bool IsServerBusy(const absl::Status& status);
// UNAVAILABLE that proves the request never reached a server that could act on it: a connection that was never
// made, or the server's refusal while it shuts down.
bool IsUnavailableBeforeSending(const absl::Status& status);
RetryReason RetryReasonOf(const absl::Status& status, Idempotency idempotency);
const char* RetryReasonName(RetryReason reason);  // "server busy", "server unavailable", "not retryable"

// A seed from std::random_device, for callers that do not need reproducible jitter.
uint64_t RandomRetrySeed();

// The waits of one retried call: Ceiling(n) is min(max_backoff, initial_backoff * multiplier^n), and Next() draws
// the next wait uniformly in [0, Ceiling(retries so far)] from a generator seeded with `seed` (splitmix64, so a seed
// gives the same waits on every platform).
class ExponentialBackoff {
 public:
  explicit ExponentialBackoff(const RetryOptions& options, uint64_t seed = RandomRetrySeed());
  std::chrono::milliseconds Ceiling(int retry) const;
  std::chrono::milliseconds Next();
  int retries() const { return retries_; }

 private:
  double Uniform01();  // [0, 1]

  RetryOptions options_;
  uint64_t state_;
  int retries_ = 0;
};

// One call's retry state: which answers are retried, the backoff, the attempts made and the time budget (counted
// from the first refused attempt, so that time spent waiting in a caller's own queue does not use it up).
class RetryState {
 public:
  RetryState(const RetryOptions& options, Idempotency idempotency, uint64_t seed = RandomRetrySeed());
  // After an attempt answered `status`: how long to wait before the next attempt, or nullopt to give up: `status`
  // is OK or not retryable, max_attempts are used up, or the wait would end past max_retry_time after the first
  // refusal. `now` is a parameter for tests.
  std::optional<std::chrono::milliseconds> NextWait(const absl::Status& status,
                                                    RetryClock::time_point now = RetryClock::now());
  int retries() const { return retries_; }  // waits handed out so far
  RetryReason last_reason() const { return last_reason_; }
  // Seconds from the first refusal to `now` (0 before any).
  double SecondsRetrying(RetryClock::time_point now = RetryClock::now()) const;

 private:
  RetryOptions options_;
  Idempotency idempotency_;
  ExponentialBackoff backoff_;
  std::optional<RetryClock::time_point> first_refusal_;
  RetryReason last_reason_ = RetryReason::kNone;
  int retries_ = 0;
};

// What a retrying caller is about to wait for (the observer's argument).
struct RetryWait {
  RetryReason reason = RetryReason::kNone;
  absl::Status status;  // the refused attempt's answer
  std::chrono::milliseconds wait{0};
  int retry = 0;  // 1 for the first retry
};
using RetryObserver = std::function<void(const RetryWait&)>;

// "server busy, retrying in 0.4 s" (the wait in tenths of a second).
std::string DescribeRetryWait(const RetryWait& wait);

// `status` with " (gave up after N retries in S s)" appended to its message when there were retries; the code
// stays, so that a caller's handling of the code is the same with or without retries.
absl::Status GaveUpAfterRetries(const absl::Status& status, const RetryState& state);

// Runs call() until it succeeds or `retry` gives up, sleeping between attempts; on_wait (optional) is told of each
// wait before it starts.
template <typename Call>
auto CallWithRetry(const RetryOptions& retry, Idempotency idempotency, Call call,
                   const RetryObserver& on_wait = nullptr) -> decltype(call()) {
  RetryState state(retry, idempotency);
  for (;;) {
    auto result = call();
    const absl::Status status = [&] {
      if constexpr (std::is_same_v<decltype(result), absl::Status>) {
        return result;
      } else {
        return result.status();
      }
    }();
    const std::optional<std::chrono::milliseconds> wait = state.NextWait(status);
    if (!wait) {
      if (status.ok() || state.retries() == 0) return result;
      return GaveUpAfterRetries(status, state);
    }
    if (on_wait) on_wait(RetryWait{state.last_reason(), status, *wait, state.retries()});
    std::this_thread::sleep_for(*wait);
  }
}

}  // namespace meshae::client
