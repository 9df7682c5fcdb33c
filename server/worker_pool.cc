#include "server/worker_pool.h"

#include <algorithm>
#include <utility>

namespace meshae::server {

WorkerPool::WorkerPool(int threads, int max_queued) : max_queued_(std::max(0, max_queued)) {
  threads = std::max(1, threads);
  threads_.reserve(threads);
  for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { WorkerLoop(); });
}

WorkerPool::~WorkerPool() { Shutdown(std::chrono::steady_clock::now()); }

bool WorkerPool::TrySubmit(std::function<void()> run, std::function<void()> abandon, int cost) {
  cost = std::max(1, cost);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!accepting_ || max_queued_ == 0) return false;
    if (!queue_.empty() && queued_cost_ + cost > max_queued_) return false;
    queue_.push_back(Task{std::move(run), std::move(abandon), cost});
    queued_cost_ += cost;
  }
  work_ready_.notify_one();
  return true;
}

int WorkerPool::queued() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(queue_.size());
}

int WorkerPool::queued_cost() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return queued_cost_;
}

int WorkerPool::running() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return running_;
}

void WorkerPool::WorkerLoop() {
  for (;;) {
    Task task;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      work_ready_.wait(lock, [this] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stop_ and nothing left
      task = std::move(queue_.front());
      queue_.pop_front();
      queued_cost_ -= task.cost;
      ++running_;
      if (queue_.empty()) queue_drained_.notify_all();
    }
    if (task.run) task.run();
    std::lock_guard<std::mutex> lock(mutex_);
    --running_;
  }
}

void WorkerPool::Shutdown(std::chrono::steady_clock::time_point drain_deadline) {
  std::deque<Task> dropped;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    if (joined_) return;
    accepting_ = false;
    queue_drained_.wait_until(lock, drain_deadline, [this] { return queue_.empty(); });
    dropped.swap(queue_);
    queued_cost_ = 0;
    stop_ = true;
    joined_ = true;
  }
  work_ready_.notify_all();
  for (Task& task : dropped) {
    if (task.abandon) task.abandon();
  }
  for (std::thread& t : threads_) {
    if (t.joinable()) t.join();
  }
}

}  // namespace meshae::server
