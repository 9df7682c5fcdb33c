#include "server/worker_pool.h"

#include <atomic>
#include <chrono>
#include <future>

#include <gtest/gtest.h>

namespace meshae::server {
namespace {

using namespace std::chrono_literals;

TEST(WorkerPoolTest, RunsTasks) {
  WorkerPool pool(2, 8);
  std::atomic<int> ran{0};
  for (int i = 0; i < 8; ++i) {
    while (!pool.TrySubmit([&] { ++ran; })) std::this_thread::sleep_for(1ms);
  }
  pool.Shutdown(std::chrono::steady_clock::now() + 5s);
  EXPECT_EQ(ran, 8);
}

TEST(WorkerPoolTest, FullQueueRefusesAtOnceAndShutdownAbandonsTheRest) {
  WorkerPool pool(1, 2);
  std::promise<void> release;
  std::shared_future<void> released = release.get_future().share();
  std::promise<void> started;
  ASSERT_TRUE(pool.TrySubmit([&] {
    started.set_value();
    released.wait();
  }));
  started.get_future().wait();  // the worker is busy; the queue is empty
  std::atomic<int> ran{0}, abandoned{0};
  EXPECT_TRUE(pool.TrySubmit([&] { ++ran; }, [&] { ++abandoned; }));
  EXPECT_TRUE(pool.TrySubmit([&] { ++ran; }, [&] { ++abandoned; }));
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(pool.TrySubmit([&] { ++ran; }, [&] { ++abandoned; }));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 100ms);
  EXPECT_EQ(pool.queued(), 2);

  std::thread releaser([&] {
    std::this_thread::sleep_for(200ms);
    release.set_value();
  });
  pool.Shutdown(std::chrono::steady_clock::now() + 50ms);  // the deadline passes with both still queued
  releaser.join();
  EXPECT_EQ(ran, 0);
  EXPECT_EQ(abandoned, 2);
  EXPECT_FALSE(pool.TrySubmit([] {}));
}

TEST(WorkerPoolTest, ShutdownDrainsBeforeTheDeadline) {
  WorkerPool pool(1, 4);
  std::atomic<int> ran{0}, abandoned{0};
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(pool.TrySubmit(
        [&] {
          std::this_thread::sleep_for(10ms);
          ++ran;
        },
        [&] { ++abandoned; }));
  }
  pool.Shutdown(std::chrono::steady_clock::now() + 10s);
  EXPECT_EQ(ran, 4);
  EXPECT_EQ(abandoned, 0);
}

}  // namespace
}  // namespace meshae::server
