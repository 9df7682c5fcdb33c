// RunBatch and AdaptiveConcurrency (client/batch_runner.h).
#include "client/batch_runner.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

namespace meshae::client {

AdaptiveConcurrency::AdaptiveConcurrency(int max_limit, double decrease_factor)
    : max_limit_(std::max(1, max_limit)),
      decrease_factor_(decrease_factor > 0 && decrease_factor < 1 ? decrease_factor : 0.5),
      limit_(max_limit_),
      lowest_(max_limit_) {}

int AdaptiveConcurrency::limit() const {
  return std::clamp(static_cast<int>(std::floor(limit_)), 1, max_limit_);
}

void AdaptiveConcurrency::OnSucceeded() {
  limit_ = std::min(static_cast<double>(max_limit_), limit_ + 1.0 / limit_);
}

bool AdaptiveConcurrency::OnRefused(uint64_t ticket) {
  if (ticket < sent_before_last_decrease_) return false;
  limit_ = std::max(1.0, limit_ * decrease_factor_);
  sent_before_last_decrease_ = sent_;
  lowest_ = std::min(lowest_, limit());
  return true;
}

namespace {

uint64_t InputSeed(uint64_t seed, size_t index) {
  return seed ^ (static_cast<uint64_t>(index) * 0x9e3779b97f4a7c15ULL);
}

}  // namespace

BatchRunStats RunBatch(size_t count, const BatchRunOptions& options, const BatchCallbacks& callbacks) {
  AdaptiveConcurrency concurrency(options.max_in_flight, options.decrease_factor);
  BatchRunStats stats;
  stats.max_in_flight = concurrency.max_limit();
  stats.limit = stats.lowest_limit = concurrency.limit();
  if (count == 0 || !callbacks.attempt) return stats;
  const uint64_t seed = options.seed != 0 ? options.seed : RandomRetrySeed();

  std::mutex mutex;  // guards everything below and `stats`
  std::condition_variable changed;
  std::mutex callback_mutex;  // makes the callbacks run one at a time, in the order of the events
  size_t next_new = 0;        // inputs from here on have not been sent yet
  int in_flight = 0;
  // Refused inputs by the time they may be sent again (the earliest first; ties in input order).
  std::multimap<RetryClock::time_point, size_t> waiting;
  // A refusal also holds back new inputs for its wait: the server asked for less load, not for another input.
  RetryClock::time_point new_inputs_not_before{};
  std::vector<std::unique_ptr<RetryState>> retry_states(count);
  std::vector<int> attempts(count, 0);

  auto worker = [&] {
    std::unique_lock<std::mutex> lock(mutex);
    // Runs `call` with the callbacks' lock taken before `mutex` is released, so that callbacks see the events in
    // order; `mutex` is held again afterwards.
    auto run_callback = [&](const auto& call) {
      std::unique_lock<std::mutex> callback_lock(callback_mutex);
      lock.unlock();
      call();
      callback_lock.unlock();
      lock.lock();
    };
    for (;;) {
      if (stats.finished == count) return;
      std::optional<size_t> index;
      std::optional<RetryClock::time_point> wake_at;
      if (in_flight < concurrency.limit()) {
        const RetryClock::time_point now = RetryClock::now();
        if (!waiting.empty() && waiting.begin()->first <= now) {
          index = waiting.begin()->second;  // a refused input first: it is older than any new one
          waiting.erase(waiting.begin());
        } else if (next_new < count && now >= new_inputs_not_before) {
          index = next_new++;
        } else {
          if (!waiting.empty()) wake_at = waiting.begin()->first;
          if (next_new < count && (!wake_at || new_inputs_not_before < *wake_at)) wake_at = new_inputs_not_before;
        }
      }
      if (!index) {
        // Nothing may be sent now: wait for an attempt to end, or for the first wait to be over.
        if (wake_at) {
          changed.wait_until(lock, *wake_at);
        } else {
          changed.wait(lock);
        }
        continue;
      }

      const size_t i = *index;
      ++in_flight;
      ++attempts[i];
      const uint64_t ticket = concurrency.OnSent();
      lock.unlock();
      const absl::Status status = callbacks.attempt(i);
      lock.lock();
      --in_flight;
      const RetryClock::time_point now = RetryClock::now();

      std::optional<std::chrono::milliseconds> wait;
      absl::Status final_status = status;
      RetryReason reason = RetryReason::kNone;
      if (status.ok()) {
        concurrency.OnSucceeded();
      } else {
        reason = RetryReasonOf(status, Idempotency::kIdempotent);
        if (reason == RetryReason::kServerBusy) ++stats.busy_refusals;
        if (reason == RetryReason::kUnavailable) ++stats.unavailable_refusals;
        if (reason != RetryReason::kNone) {
          concurrency.OnRefused(ticket);
          if (!retry_states[i]) {
            retry_states[i] = std::make_unique<RetryState>(options.retry, Idempotency::kIdempotent, InputSeed(seed, i));
          }
          wait = retry_states[i]->NextWait(status, now);
          if (!wait) final_status = GaveUpAfterRetries(status, *retry_states[i]);
        }
      }
      stats.limit = concurrency.limit();
      stats.lowest_limit = concurrency.lowest_limit();

      if (wait) {
        ++stats.retries;
        waiting.emplace(now + *wait, i);
        new_inputs_not_before = std::max(new_inputs_not_before, now + *wait);
        changed.notify_all();
        if (callbacks.on_retry) {
          const RetryWait event{reason, status, *wait, retry_states[i]->retries()};
          const BatchRunStats snapshot = stats;
          run_callback([&] { callbacks.on_retry(i, event, snapshot); });
        }
        continue;
      }
      ++stats.finished;
      ++(final_status.ok() ? stats.succeeded : stats.failed);
      changed.notify_all();
      if (callbacks.on_finished) {
        const BatchItemOutcome outcome{i, final_status, attempts[i]};
        const BatchRunStats snapshot = stats;
        run_callback([&] { callbacks.on_finished(outcome, snapshot); });
      }
    }
  };

  const size_t threads = std::min<size_t>(count, static_cast<size_t>(concurrency.max_limit()));
  std::vector<std::thread> pool;
  pool.reserve(threads);
  for (size_t t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
  return stats;
}

}  // namespace meshae::client
