#include "core/spectral/operator_cache.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <future>
#include <fstream>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "tests/core/spectral/test_shapes.h"

namespace meshae {
namespace {

namespace fs = std::filesystem;

MeshOperatorOptions SmallOptions() {
  MeshOperatorOptions options;
  options.k_eig = 16;
  return options;
}

class TempDir {
 public:
  TempDir() : path_(fs::temp_directory_path() / ("meshae_cache_" + std::to_string(::getpid()) + "_" +
                                                 ::testing::UnitTest::GetInstance()->current_test_info()->name())) {
    fs::remove_all(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  std::string path() const { return path_.string(); }

 private:
  fs::path path_;
};

TEST(OperatorCacheTest, SecondRequestIsAMemoryHitWithTheSameObject) {
  OperatorCache cache;
  const TriMesh mesh = testing::MakeLumpyEllipsoid(2);
  auto first = cache.GetOrCompute(mesh, SmallOptions());
  auto second = cache.GetOrCompute(mesh, SmallOptions());
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_EQ(first->get(), second->get());
  EXPECT_EQ(cache.stats().misses, 1);
  EXPECT_EQ(cache.stats().memory_hits, 1);
}

TEST(OperatorCacheTest, DifferentOptionsOrMeshesMiss) {
  OperatorCache cache;
  const TriMesh mesh = testing::MakeLumpyEllipsoid(2);
  MeshOperatorOptions other = SmallOptions();
  other.k_eig = 20;
  TriMesh moved = mesh;
  moved.V(0, 0) += 1e-3;
  ASSERT_TRUE(cache.GetOrCompute(mesh, SmallOptions()).ok());
  ASSERT_TRUE(cache.GetOrCompute(mesh, other).ok());
  ASSERT_TRUE(cache.GetOrCompute(moved, SmallOptions()).ok());
  EXPECT_EQ(cache.stats().misses, 3);
}

TEST(OperatorCacheTest, DiskTierSurvivesANewCacheAndRejectsCorruptFiles) {
  TempDir dir;
  const TriMesh mesh = testing::MakeLumpyEllipsoid(2);
  std::shared_ptr<const MeshOperators> computed;
  {
    OperatorCache cache({.max_memory_bytes = size_t{1} << 30, .disk_directory = dir.path()});
    computed = cache.GetOrCompute(mesh, SmallOptions()).value();
  }
  {
    OperatorCache cache({.max_memory_bytes = size_t{1} << 30, .disk_directory = dir.path()});
    auto loaded = cache.GetOrCompute(mesh, SmallOptions());
    ASSERT_TRUE(loaded.ok());
    EXPECT_EQ(cache.stats().disk_hits, 1);
    EXPECT_EQ(cache.stats().misses, 0);
    EXPECT_EQ((*loaded)->evecs, computed->evecs);
  }
  // Corrupt every file on disk: the next cache must detect it and recompute.
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    std::fstream f(entry.path(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(100);
    f.put('\x7f');
  }
  OperatorCache cache({.max_memory_bytes = size_t{1} << 30, .disk_directory = dir.path()});
  auto recomputed = cache.GetOrCompute(mesh, SmallOptions());
  ASSERT_TRUE(recomputed.ok());
  EXPECT_EQ(cache.stats().rejected_entries, 1);
  EXPECT_EQ(cache.stats().misses, 1);
  EXPECT_EQ((*recomputed)->evals, computed->evals);
}

TEST(OperatorCacheTest, MemoryBoundEvictsLeastRecentlyUsed) {
  const TriMesh a = testing::MakeLumpyEllipsoid(2);
  const size_t one_entry = ComputeMeshOperators(a, SmallOptions())->ApproximateBytes();
  OperatorCache cache({.max_memory_bytes = one_entry * 5 / 2, .disk_directory = ""});
  std::vector<TriMesh> meshes;
  for (int i = 0; i < 3; ++i) {
    TriMesh m = a;
    m.V *= 1.0 + 0.1 * i;
    meshes.push_back(m);
    ASSERT_TRUE(cache.GetOrCompute(m, SmallOptions()).ok());
  }
  EXPECT_EQ(cache.stats().evictions, 1);
  EXPECT_LE(cache.stats().memory_bytes, one_entry * 5 / 2);
  ASSERT_TRUE(cache.GetOrCompute(meshes[2], SmallOptions()).ok());  // still cached
  EXPECT_EQ(cache.stats().memory_hits, 1);
  ASSERT_TRUE(cache.GetOrCompute(meshes[0], SmallOptions()).ok());  // evicted: recomputed
  EXPECT_EQ(cache.stats().misses, 4);
}

TEST(OperatorCacheTest, ConcurrentRequestsForOneMeshComputeOnce) {
  OperatorCache cache;
  const TriMesh mesh = testing::MakeLumpyEllipsoid(3);
  std::vector<std::thread> threads;
  std::vector<const MeshOperators*> seen(6, nullptr);
  for (int t = 0; t < 6; ++t) {
    threads.emplace_back([&, t] {
      auto r = cache.GetOrCompute(mesh, SmallOptions());
      if (r.ok()) seen[t] = r->get();
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(cache.stats().misses, 1);
  for (const MeshOperators* p : seen) EXPECT_EQ(p, seen[0]);
}

TEST(OperatorCacheTest, ErrorsAreReturnedNotCached) {
  OperatorCache cache;
  EXPECT_FALSE(cache.GetOrCompute(TriMesh{}, SmallOptions()).ok());
  EXPECT_EQ(cache.stats().memory_entries, 0u);
}

}  // namespace
}  // namespace meshae

namespace meshae {
namespace {

// A caller whose request is cancelled stops its own computation; another caller waiting for the same operators is
// not failed by that cancellation: it computes them itself.
TEST(OperatorCacheTest, OneCallersCancellationDoesNotFailAnotherWaitingForTheSameMesh) {
  OperatorCache cache;
  const TriMesh mesh = testing::MakeLumpyEllipsoid(4);
  std::promise<void> computing;
  std::atomic<bool> signalled{false};
  MeshOperatorOptions cancelled = SmallOptions();
  cancelled.eigensolver.cancel = [&]() -> absl::Status {
    if (!signalled.exchange(true)) computing.set_value();
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // gives the second caller time to start waiting
    return absl::CancelledError("the client went away");
  };
  absl::StatusOr<std::shared_ptr<const MeshOperators>> first, second;
  std::thread a([&] { first = cache.GetOrCompute(mesh, cancelled); });
  computing.get_future().wait();
  std::thread b([&] { second = cache.GetOrCompute(mesh, SmallOptions()); });
  a.join();
  b.join();
  EXPECT_TRUE(absl::IsCancelled(first.status())) << first.status();
  ASSERT_TRUE(second.ok()) << second.status();
  EXPECT_EQ((*second)->k(), 16);
  EXPECT_TRUE(cache.GetOrCompute(mesh, SmallOptions()).ok());
  EXPECT_EQ(cache.stats().memory_hits, 1);
}

}  // namespace
}  // namespace meshae
