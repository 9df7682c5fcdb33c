// The retry decision and the backoff (client/retry_policy.h).
#include "client/retry_policy.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace meshae::client {

bool IsServerBusy(const absl::Status& status) {
  if (status.code() != absl::StatusCode::kResourceExhausted) return false;
  // The texts of server/call_setup.cc BusyError, server/streams.cc WatcherSlots and core/service/training_jobs.cc
  // Queue. Matched as substrings so that a prefix the client adds (e.g. "... after N attempts: ") does not hide them.
  const absl::string_view message = status.message();
  return absl::StrContains(message, "server busy") || absl::StrContains(message, "training jobs are already queued");
}

bool IsUnavailableBeforeSending(const absl::Status& status) {
  if (status.code() != absl::StatusCode::kUnavailable) return false;
  // gRPC's texts for a connection that was never made (grpc 1.51: "failed to connect to all addresses; last error:
  // UNKNOWN: ipv4:127.0.0.1:1: Failed to connect to remote host: Connection refused"), and the server's refusal
  // while it shuts down (server/call_setup.cc ShuttingDownError, core/service/training_jobs.cc Queue), which it
  // sends for a call it never queued or never ran.
  const std::string message = absl::AsciiStrToLower(status.message());
  return absl::StrContains(message, "failed to connect") || absl::StrContains(message, "connection refused") ||
         absl::StrContains(message, "dns resolution failed") ||
         absl::StrContains(message, "the server is shutting down");
}

RetryReason RetryReasonOf(const absl::Status& status, Idempotency idempotency) {
  if (IsServerBusy(status)) return RetryReason::kServerBusy;  // refused before anything ran, whatever the call
  if (status.code() == absl::StatusCode::kUnavailable &&
      (idempotency == Idempotency::kIdempotent || IsUnavailableBeforeSending(status))) {
    return RetryReason::kUnavailable;
  }
  return RetryReason::kNone;
}

const char* RetryReasonName(RetryReason reason) {
  switch (reason) {
    case RetryReason::kServerBusy: return "server busy";
    case RetryReason::kUnavailable: return "server unavailable";
    case RetryReason::kNone: break;
  }
  return "not retryable";
}

uint64_t RandomRetrySeed() {
  std::random_device device;
  return (static_cast<uint64_t>(device()) << 32) ^ device();
}

ExponentialBackoff::ExponentialBackoff(const RetryOptions& options, uint64_t seed)
    : options_(options), state_(seed) {}

std::chrono::milliseconds ExponentialBackoff::Ceiling(int retry) const {
  const double initial = static_cast<double>(std::max<int64_t>(0, options_.initial_backoff.count()));
  const double cap = static_cast<double>(std::max<int64_t>(0, options_.max_backoff.count()));
  const double multiplier = std::max(1.0, options_.backoff_multiplier);
  // pow overflows to inf for a large retry count; min() then gives the cap.
  const double ceiling = std::min(cap, initial * std::pow(multiplier, std::max(0, retry)));
  return std::chrono::milliseconds(static_cast<int64_t>(std::llround(ceiling)));
}

double ExponentialBackoff::Uniform01() {
  // splitmix64: tiny, and the same numbers from the same seed on every platform (std's distributions are not).
  uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) / static_cast<double>((uint64_t{1} << 53) - 1);
}

std::chrono::milliseconds ExponentialBackoff::Next() {
  const double ceiling = static_cast<double>(Ceiling(retries_).count());
  ++retries_;
  return std::chrono::milliseconds(static_cast<int64_t>(std::llround(ceiling * Uniform01())));
}

RetryState::RetryState(const RetryOptions& options, Idempotency idempotency, uint64_t seed)
    : options_(options), idempotency_(idempotency), backoff_(options, seed) {}

std::optional<std::chrono::milliseconds> RetryState::NextWait(const absl::Status& status,
                                                              RetryClock::time_point now) {
  last_reason_ = RetryReasonOf(status, idempotency_);
  if (last_reason_ == RetryReason::kNone) return std::nullopt;
  if (!first_refusal_) first_refusal_ = now;
  const int attempts_made = retries_ + 1;
  if (options_.max_attempts > 0 && attempts_made >= options_.max_attempts) return std::nullopt;
  if (options_.max_retry_time.count() <= 0) return std::nullopt;
  const std::chrono::milliseconds wait = backoff_.Next();
  if (now + wait > *first_refusal_ + options_.max_retry_time) return std::nullopt;
  ++retries_;
  return wait;
}

double RetryState::SecondsRetrying(RetryClock::time_point now) const {
  return first_refusal_ ? std::chrono::duration<double>(now - *first_refusal_).count() : 0.0;
}

std::string DescribeRetryWait(const RetryWait& wait) {
  return absl::StrFormat("%s, retrying in %.1f s", RetryReasonName(wait.reason),
                         static_cast<double>(wait.wait.count()) / 1000.0);
}

absl::Status GaveUpAfterRetries(const absl::Status& status, const RetryState& state) {
  if (status.ok() || state.retries() == 0) return status;
  return absl::Status(status.code(), absl::StrFormat("%s (gave up after %d retries in %.1f s)", status.message(),
                                                     state.retries(), state.SecondsRetrying()));
}

}  // namespace meshae::client
