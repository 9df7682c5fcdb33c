// A fixed number of threads and a bounded queue for the server's heavy work (docs/design.md section 9: nothing heavy
// runs on gRPC threads). TrySubmit never blocks: a full queue is the caller's RESOURCE_EXHAUSTED. The queue is
// bounded in units of work, not in tasks (docs/design.md section 9.5): a task costs what its request weighs (a large
// mesh several units), so a few large requests cannot fill the queue with hours of work that small ones wait behind.
#pragma once

#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace meshae::server {

class WorkerPool {
 public:
  // `threads` >= 1 workers; at most `max_queued` units of work wait beyond the running ones.
  WorkerPool(int threads, int max_queued);
  ~WorkerPool();  // Shutdown(now) when not done yet
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // Queues `run`, which weighs `cost` units (>= 1); false at once when the queue cannot take that much more or the
  // pool is shutting down. An empty queue takes any one task (with max_queued > 0), so that no request is too
  // large to ever run. `abandon` (optional) is called instead of `run` when the task is dropped at shutdown, so
  // that its RPC can still be finished.
  bool TrySubmit(std::function<void()> run, std::function<void()> abandon = nullptr, int cost = 1);

  // Refuses new tasks, lets the workers run what is queued until `drain_deadline`, then abandons what is still
  // queued, waits for the running tasks and joins the threads. Idempotent.
  void Shutdown(std::chrono::steady_clock::time_point drain_deadline);

  int queued() const;       // tasks waiting
  int queued_cost() const;  // their units of work
  int running() const;      // tasks being run
  int max_queued() const { return max_queued_; }
  int threads() const { return static_cast<int>(threads_.size()); }

 private:
  struct Task {
    std::function<void()> run;
    std::function<void()> abandon;
    int cost = 1;
  };
  void WorkerLoop();

  const int max_queued_;
  mutable std::mutex mutex_;
  std::condition_variable work_ready_;
  std::condition_variable queue_drained_;
  std::deque<Task> queue_;
  int queued_cost_ = 0;
  int running_ = 0;
  bool accepting_ = true;
  bool stop_ = false;
  bool joined_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace meshae::server
