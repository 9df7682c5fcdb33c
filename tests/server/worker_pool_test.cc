#include "server/worker_pool.h"

#include <atomic>
#include <chrono>
#include <future>

#include <gtest/gtest.h>

#include "tests/server/busy_worker.h"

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

namespace meshae::server {
namespace {

// The queue is bounded in units of work: a heavy task fills it alone, an empty queue still takes any task, and
// light tasks are refused only when the units they add do not fit.
TEST(WorkerPoolTest, TheQueueIsBoundedInUnitsOfWork) {
  WorkerPool pool(1, 4);
  testing::BusyWorker busy(pool);
  ASSERT_TRUE(busy.occupied());
  EXPECT_EQ(pool.running(), 1);
  EXPECT_TRUE(pool.TrySubmit([] {}, nullptr, 10));  // heavier than the whole queue: taken, the queue was empty
  EXPECT_FALSE(pool.TrySubmit([] {}, nullptr, 1));  // nothing more fits behind it
  EXPECT_EQ(pool.queued(), 1);
  EXPECT_EQ(pool.queued_cost(), 10);
  busy.Release();
  pool.Shutdown(std::chrono::steady_clock::now() + 5s);
  EXPECT_EQ(pool.queued_cost(), 0);

  WorkerPool light(1, 4);
  testing::BusyWorker busy_light(light);
  ASSERT_TRUE(busy_light.occupied());
  EXPECT_TRUE(light.TrySubmit([] {}, nullptr, 3));
  EXPECT_FALSE(light.TrySubmit([] {}, nullptr, 2));  // 3 + 2 > 4
  EXPECT_TRUE(light.TrySubmit([] {}, nullptr, 1));   // 3 + 1 = 4
  busy_light.Release();
  light.Shutdown(std::chrono::steady_clock::now() + 5s);
}

}  // namespace
}  // namespace meshae::server
