// Upload areas on a store shared by replicas: a starting server removes only what no live process owns.
#include "server/upload_area.h"

#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "tests/testing/scratch_dir.h"

namespace meshae::server {
namespace {

namespace fs = std::filesystem;

TEST(UploadAreaTest, AStartingServerKeepsTheUploadsOfLiveReplicas) {
  testing::ScratchDir scratch("upload_area");
  const std::string root = scratch.Sub("uploads");
  auto first = UploadArea::Open(root);
  ASSERT_TRUE(first.ok()) << first.status();
  const fs::path queued = fs::path((*first)->directory()) / "upload-abc123";
  fs::create_directories(queued);
  std::ofstream(queued / "meshae_dataset.json") << "{}";

  // A second replica starts on the same volume: the first one's queued upload survives.
  auto second = UploadArea::Open(root);
  ASSERT_TRUE(second.ok()) << second.status();
  EXPECT_NE((*first)->directory(), (*second)->directory());
  EXPECT_TRUE(fs::exists(queued / "meshae_dataset.json"));

  // The area of a process that died (its owner file is there, nobody holds its lock) goes at the next start.
  const fs::path dead = fs::path(root) / "gone-host-1-0000";
  fs::create_directories(dead / "upload-x");
  std::ofstream(dead / kUploadOwnerFile).flush();
  // Uploads of servers from before areas existed: kept while young, removed once old.
  const fs::path young = fs::path(root) / "upload-young";
  const fs::path old = fs::path(root) / "upload-old";
  fs::create_directories(young);
  fs::create_directories(old);
  fs::last_write_time(old, fs::file_time_type::clock::now() - std::chrono::hours(24 * 8));
  auto third = UploadArea::Open(root);
  ASSERT_TRUE(third.ok()) << third.status();
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_TRUE(fs::exists(young));
  EXPECT_FALSE(fs::exists(old));
  EXPECT_TRUE(fs::exists(queued));  // still owned by `first`

  // A server that stops removes its own area, and only that.
  const std::string first_dir = (*first)->directory();
  first->reset();
  EXPECT_FALSE(fs::exists(first_dir));
  EXPECT_TRUE(fs::exists((*second)->directory()));
}

}  // namespace
}  // namespace meshae::server
