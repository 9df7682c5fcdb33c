// A fixed number of threads and a bounded queue for the server's heavy work (docs/design.md section 9: nothing heavy
// runs on gRPC threads). TrySubmit never blocks: a full queue is the caller's RESOURCE_EXHAUSTED.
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
  // `threads` >= 1 workers; at most `max_queued` tasks wait beyond the running ones.
  WorkerPool(int threads, int max_queued);
  ~WorkerPool();  // Shutdown(now) when not done yet
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // Queues `run`; false at once when the queue is full or the pool is shutting down. `abandon` (optional) is
  // called instead of `run` when the task is dropped at shutdown, so that its RPC can still be finished.
  bool TrySubmit(std::function<void()> run, std::function<void()> abandon = nullptr);

  // Refuses new tasks, lets the workers run what is queued until `drain_deadline`, then abandons what is still
  // queued, waits for the running tasks and joins the threads. Idempotent.
  void Shutdown(std::chrono::steady_clock::time_point drain_deadline);

  int queued() const;
  int max_queued() const { return max_queued_; }
  int threads() const { return static_cast<int>(threads_.size()); }

 private:
  struct Task {
    std::function<void()> run;
    std::function<void()> abandon;
  };
  void WorkerLoop();

  const int max_queued_;
  mutable std::mutex mutex_;
  std::condition_variable work_ready_;
  std::condition_variable queue_drained_;
  std::deque<Task> queue_;
  bool accepting_ = true;
  bool stop_ = false;
  bool joined_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace meshae::server
