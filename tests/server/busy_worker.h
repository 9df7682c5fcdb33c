// Occupies one worker of a WorkerPool until released, so that what a test queues behind it stays queued.
#pragma once

#include <future>

#include <gtest/gtest.h>

#include "server/worker_pool.h"

namespace meshae::server::testing {

class BusyWorker {
 public:
  // Submits a task that blocks a worker; returns once it runs (occupied() false when the pool refused it).
  explicit BusyWorker(WorkerPool& pool) : released_(release_.get_future().share()) {
    std::promise<void> started;
    std::future<void> running = started.get_future();
    occupied_ = pool.TrySubmit([this, &started] {
      started.set_value();
      released_.wait();
    });
    if (occupied_) running.wait();
  }
  ~BusyWorker() { Release(); }
  BusyWorker(const BusyWorker&) = delete;
  BusyWorker& operator=(const BusyWorker&) = delete;

  bool occupied() const { return occupied_; }
  void Release() {
    if (!released_flag_) release_.set_value();
    released_flag_ = true;
  }

 private:
  std::promise<void> release_;
  std::shared_future<void> released_;
  bool occupied_ = false;
  bool released_flag_ = false;
};

}  // namespace meshae::server::testing
