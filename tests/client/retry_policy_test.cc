// client/retry_policy.h and the AIMD limit of client/batch_runner.h, without a server: which answers are retried
// (the server's busy refusal but not a size cap; UNAVAILABLE only before sending for a call that is not
// idempotent), the backoff's ceilings and its seeded full jitter, the time and attempt budgets, and the limit's
// decrease (once per round) and increase.
#include <chrono>
#include <set>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "client/batch_runner.h"
#include "client/retry_policy.h"

namespace meshae::client {
namespace {

using std::chrono::milliseconds;

TEST(RetryPolicyTest, TheServersBusyRefusalsAreRetryable) {
  // The texts of server/call_setup.cc BusyError, server/streams.cc and core/service/training_jobs.cc.
  for (const char* message : {"server busy: 4 requests queued", "server busy: 16 operations are being watched",
                              "8 training jobs are already queued (limit 8)"}) {
    const absl::Status busy = absl::ResourceExhaustedError(message);
    EXPECT_TRUE(IsServerBusy(busy)) << message;
    EXPECT_EQ(RetryReasonOf(busy, Idempotency::kIdempotent), RetryReason::kServerBusy) << message;
    EXPECT_EQ(RetryReasonOf(busy, Idempotency::kNotIdempotent), RetryReason::kServerBusy) << message;
  }
}

TEST(RetryPolicyTest, ASizeCapIsNotRetryable) {
  for (const char* message : {"mesh: Draco stream of 70000000 bytes is over the cap of 67108864",
                              "invalid mesh: too many vertices: 3000000 > 2000000",
                              "mesh: decoded Draco mesh has 5000 points and 4998 faces, over the caps of 1000 and 2000",
                              "Received message larger than max (80000000 vs. 67108864)",
                              "Encode request is 2000 bytes, over the max message size of 1000 bytes (refused before "
                              "sending)"}) {
    const absl::Status cap = absl::ResourceExhaustedError(message);
    EXPECT_FALSE(IsServerBusy(cap)) << message;
    EXPECT_EQ(RetryReasonOf(cap, Idempotency::kIdempotent), RetryReason::kNone) << message;
  }
  // The busy text under another code is not the busy refusal.
  EXPECT_FALSE(IsServerBusy(absl::InternalError("server busy: 4 requests queued")));
}

TEST(RetryPolicyTest, OtherErrorsAreNotRetryable) {
  for (const absl::Status& status :
       {absl::OkStatus(), absl::InvalidArgumentError("invalid mesh: 3 degenerate faces"),
        absl::NotFoundError("no model 'x'"), absl::DeadlineExceededError("Deadline Exceeded"),
        absl::UnauthenticatedError("missing bearer token"), absl::InternalError("boom")}) {
    EXPECT_EQ(RetryReasonOf(status, Idempotency::kIdempotent), RetryReason::kNone) << status;
    EXPECT_EQ(RetryReasonOf(status, Idempotency::kNotIdempotent), RetryReason::kNone) << status;
  }
}

TEST(RetryPolicyTest, UnavailableIsRetriedForANonIdempotentCallOnlyBeforeSending) {
  const absl::Status refused = absl::UnavailableError(
      "failed to connect to all addresses; last error: UNKNOWN: ipv4:127.0.0.1:1: Failed to connect to remote host: "
      "Connection refused");
  const absl::Status after_attempts =
      absl::UnavailableError("127.0.0.1:1 unavailable after 4 attempts: Connection refused");
  const absl::Status shutting_down = absl::UnavailableError("the server is shutting down");
  for (const absl::Status& before : {refused, after_attempts, shutting_down}) {
    EXPECT_TRUE(IsUnavailableBeforeSending(before)) << before;
    EXPECT_EQ(RetryReasonOf(before, Idempotency::kNotIdempotent), RetryReason::kUnavailable) << before;
  }
  // After the request went out the server may have started the job: an idempotent call is retried, Train is not.
  for (const char* message : {"Socket closed", "Connection reset by peer", "GOAWAY received"}) {
    const absl::Status lost = absl::UnavailableError(message);
    EXPECT_FALSE(IsUnavailableBeforeSending(lost)) << message;
    EXPECT_EQ(RetryReasonOf(lost, Idempotency::kIdempotent), RetryReason::kUnavailable) << message;
    EXPECT_EQ(RetryReasonOf(lost, Idempotency::kNotIdempotent), RetryReason::kNone) << message;
  }
}

TEST(RetryPolicyTest, BackoffCeilingsDoubleFromTheInitialUpToTheCap) {
  const RetryOptions defaults;
  EXPECT_EQ(defaults.initial_backoff, milliseconds(100));
  EXPECT_EQ(defaults.backoff_multiplier, 2);
  EXPECT_EQ(defaults.max_backoff, milliseconds(5000));
  const ExponentialBackoff backoff(defaults, 1);
  std::vector<int64_t> ceilings;
  for (int retry = 0; retry < 9; ++retry) ceilings.push_back(backoff.Ceiling(retry).count());
  EXPECT_THAT(ceilings, testing::ElementsAre(100, 200, 400, 800, 1600, 3200, 5000, 5000, 5000));
  EXPECT_EQ(backoff.Ceiling(10000).count(), 5000);  // no overflow
}

TEST(RetryPolicyTest, FullJitterIsUniformUnderTheCeilingAndSeeded) {
  const RetryOptions options;
  ExponentialBackoff a(options, 42), b(options, 42), c(options, 43);
  std::vector<int64_t> from_a, from_b, from_c;
  for (int retry = 0; retry < 12; ++retry) {
    const int64_t wait = a.Next().count();
    EXPECT_GE(wait, 0);
    EXPECT_LE(wait, a.Ceiling(retry).count());
    from_a.push_back(wait);
    from_b.push_back(b.Next().count());
    from_c.push_back(c.Next().count());
  }
  EXPECT_EQ(from_a, from_b);  // the same seed, the same waits
  EXPECT_NE(from_a, from_c);
  EXPECT_EQ(a.retries(), 12);

  // Full jitter: the waits at the cap spread over all of [0, 5000], with a mean near the middle.
  ExponentialBackoff capped(options, 7);
  for (int retry = 0; retry < 6; ++retry) capped.Next();
  double sum = 0;
  int64_t lowest = 5000, highest = 0;
  constexpr int kDraws = 4000;
  for (int k = 0; k < kDraws; ++k) {
    const int64_t wait = capped.Next().count();
    sum += static_cast<double>(wait);
    lowest = std::min(lowest, wait);
    highest = std::max(highest, wait);
  }
  EXPECT_NEAR(sum / kDraws, 2500, 150);
  EXPECT_LT(lowest, 100);
  EXPECT_GT(highest, 4900);
}

TEST(RetryPolicyTest, RetryStateGivesUpWhenTheNextWaitWouldPassTheRetryTime) {
  RetryOptions options;
  options.max_retry_time = milliseconds(3000);
  RetryState state(options, Idempotency::kIdempotent, 5);
  const absl::Status busy = absl::ResourceExhaustedError("server busy: 4 requests queued");
  RetryClock::time_point now{};  // a clock of its own: the test does not sleep
  const RetryClock::time_point first = now;
  int waits = 0;
  for (;;) {
    std::optional<milliseconds> wait = state.NextWait(busy, now);
    if (!wait) break;
    ++waits;
    now += *wait;
    EXPECT_LE(now - first, options.max_retry_time);
    now += milliseconds(10);  // the attempt itself
  }
  EXPECT_GT(waits, 2);
  EXPECT_EQ(state.retries(), waits);
  EXPECT_EQ(state.last_reason(), RetryReason::kServerBusy);
}

TEST(RetryPolicyTest, RetryStateStopsAtMaxAttemptsAndNeverRetriesTheRest) {
  RetryOptions options;
  options.max_attempts = 3;
  const absl::Status busy = absl::ResourceExhaustedError("server busy: 4 requests queued");
  RetryState state(options, Idempotency::kNotIdempotent, 1);
  EXPECT_TRUE(state.NextWait(busy).has_value());
  EXPECT_TRUE(state.NextWait(busy).has_value());
  EXPECT_FALSE(state.NextWait(busy).has_value());  // 3 attempts made
  EXPECT_EQ(state.retries(), 2);

  RetryState other(RetryOptions{}, Idempotency::kNotIdempotent, 1);
  EXPECT_FALSE(other.NextWait(absl::InvalidArgumentError("bad request")).has_value());
  EXPECT_FALSE(other.NextWait(absl::UnavailableError("Socket closed")).has_value());
  EXPECT_FALSE(other.NextWait(absl::OkStatus()).has_value());
  EXPECT_EQ(other.retries(), 0);

  RetryState disabled(RetryOptions::Disabled(), Idempotency::kIdempotent, 1);
  EXPECT_FALSE(disabled.NextWait(busy).has_value());
}

TEST(RetryPolicyTest, DescribesAWaitAndKeepsTheCodeWhenGivingUp) {
  RetryWait wait;
  wait.reason = RetryReason::kServerBusy;
  wait.wait = milliseconds(380);
  EXPECT_EQ(DescribeRetryWait(wait), "server busy, retrying in 0.4 s");
  wait.reason = RetryReason::kUnavailable;
  wait.wait = milliseconds(1240);
  EXPECT_EQ(DescribeRetryWait(wait), "server unavailable, retrying in 1.2 s");

  RetryState state(RetryOptions{}, Idempotency::kIdempotent, 1);
  const absl::Status busy = absl::ResourceExhaustedError("server busy: 4 requests queued");
  EXPECT_EQ(GaveUpAfterRetries(busy, state), busy);  // no retries: unchanged
  ASSERT_TRUE(state.NextWait(busy).has_value());
  const absl::Status gave_up = GaveUpAfterRetries(busy, state);
  EXPECT_EQ(gave_up.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(std::string(gave_up.message()), testing::StartsWith("server busy: 4 requests queued (gave up after 1 "));
}

TEST(RetryPolicyTest, CallWithRetryRetriesUntilSuccess) {
  RetryOptions options;
  options.initial_backoff = milliseconds(1);
  options.max_backoff = milliseconds(2);
  int calls = 0;
  std::vector<RetryReason> waits;
  absl::StatusOr<int> result = CallWithRetry(
      options, Idempotency::kNotIdempotent,
      [&]() -> absl::StatusOr<int> {
        if (++calls < 3) return absl::ResourceExhaustedError("server busy: 1 requests queued");
        return 7;
      },
      [&](const RetryWait& wait) { waits.push_back(wait.reason); });
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(*result, 7);
  EXPECT_EQ(calls, 3);
  EXPECT_THAT(waits, testing::ElementsAre(RetryReason::kServerBusy, RetryReason::kServerBusy));

  calls = 0;
  absl::Status refused = CallWithRetry(options, Idempotency::kNotIdempotent, [&] {
    ++calls;
    return absl::InvalidArgumentError("no such dataset");
  });
  EXPECT_EQ(refused.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(refused.message(), "no such dataset");
  EXPECT_EQ(calls, 1);
}

TEST(AdaptiveConcurrencyTest, StartsAtTheMaximumAndHalvesOncePerRound) {
  AdaptiveConcurrency limit(8, 0.5);
  EXPECT_EQ(limit.limit(), 8);
  std::vector<uint64_t> round;
  for (int k = 0; k < 8; ++k) round.push_back(limit.OnSent());
  EXPECT_TRUE(limit.OnRefused(round[2]));
  EXPECT_EQ(limit.limit(), 4);
  // The rest of the round was sent under the old limit: no further decrease for them.
  EXPECT_FALSE(limit.OnRefused(round[3]));
  EXPECT_FALSE(limit.OnRefused(round[7]));
  EXPECT_EQ(limit.limit(), 4);
  // An attempt sent after the decrease that is refused again halves again, down to 1 and no lower.
  EXPECT_TRUE(limit.OnRefused(limit.OnSent()));
  EXPECT_EQ(limit.limit(), 2);
  EXPECT_TRUE(limit.OnRefused(limit.OnSent()));
  EXPECT_TRUE(limit.OnRefused(limit.OnSent()));
  EXPECT_EQ(limit.limit(), 1);
  EXPECT_EQ(limit.lowest_limit(), 1);
}

TEST(AdaptiveConcurrencyTest, GrowsBackByAboutOnePerLimitSuccessesUpToTheMaximum) {
  AdaptiveConcurrency limit(4, 0.5);
  EXPECT_TRUE(limit.OnRefused(limit.OnSent()));
  EXPECT_TRUE(limit.OnRefused(limit.OnSent()));
  EXPECT_EQ(limit.limit(), 1);
  limit.OnSucceeded();  // 1 + 1/1
  EXPECT_EQ(limit.limit(), 2);
  limit.OnSucceeded();  // 2.5
  EXPECT_EQ(limit.limit(), 2);
  limit.OnSucceeded();  // 2.9
  limit.OnSucceeded();  // 3.24
  EXPECT_EQ(limit.limit(), 3);
  for (int k = 0; k < 100; ++k) limit.OnSucceeded();
  EXPECT_EQ(limit.limit(), 4);  // never above the maximum
  EXPECT_EQ(limit.lowest_limit(), 1);
}

}  // namespace
}  // namespace meshae::client
