#include "server/training_data.h"

#include <filesystem>

#include <gtest/gtest.h>

namespace meshae::server {
namespace {

namespace fs = std::filesystem;

TEST(TrainingDataTest, DatasetNames) {
  EXPECT_TRUE(CheckDatasetName("faust_r").ok());
  EXPECT_TRUE(CheckDatasetName("a-b.c_1").ok());
  for (const char* bad : {"", ".", "..", ".hidden", "a/b", "../x", "a b", "a\\b"}) {
    EXPECT_EQ(CheckDatasetName(bad).code(), absl::StatusCode::kInvalidArgument) << bad;
  }
}

TEST(TrainingDataTest, ResolveStaysInsideTheRoot) {
  const fs::path base = fs::path(testing::TempDir()) / "meshae_training_data_test";
  fs::remove_all(base);
  fs::create_directories(base / "root" / "good");
  fs::create_directories(base / "outside");
  fs::create_symlink(base / "outside", base / "root" / "escape");
  const std::string root = (base / "root").string();

  EXPECT_EQ(ResolveServerDataset("", "good").status().code(), absl::StatusCode::kFailedPrecondition);
  auto good = ResolveServerDataset(root, "good");
  ASSERT_TRUE(good.ok()) << good.status();
  EXPECT_EQ(*good, fs::weakly_canonical(base / "root" / "good").string());
  EXPECT_EQ(ResolveServerDataset(root, "missing").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(ResolveServerDataset(root, "..").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(ResolveServerDataset(root, "escape").ok());
  fs::remove_all(base);
}

}  // namespace
}  // namespace meshae::server
