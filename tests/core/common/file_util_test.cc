#include "core/common/file_util.h"
#include "tests/testing/scratch_dir.h"

#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace meshae {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::StartsWith;

// A fresh directory per test (tests/testing/scratch_dir.h).
class ScratchDir : public meshae::testing::ScratchDir {
 public:
  ScratchDir() : meshae::testing::ScratchDir("file_util_test") {}
};

std::string Contents(const std::string& path) { return ReadFileToString(path).value(); }

TEST(FileUtilTest, WriteAtomicallyThenReadBack) {
  ScratchDir scratch;
  ASSERT_TRUE(WriteFileAtomically(scratch.Sub("a.txt"), "hello").ok());
  EXPECT_EQ(Contents(scratch.Sub("a.txt")), "hello");
  EXPECT_EQ(ReadFileToString(scratch.Sub("a.txt"), 4).status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(ReadFileToString(scratch.Sub("missing")).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(scratch.Entries(), std::vector<std::string>{"a.txt"});
}

TEST(MakeStagingDirectoryTest, CreatesAUniqueEmptySibling) {
  ScratchDir scratch;
  const std::string final_dir = scratch.Sub("model");
  absl::StatusOr<std::string> a = MakeStagingDirectory(final_dir);
  absl::StatusOr<std::string> b = MakeStagingDirectory(final_dir + "/");  // trailing slash: same sibling prefix
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_NE(*a, *b);
  for (const std::string& s : {*a, *b}) {
    EXPECT_THAT(s, StartsWith(final_dir + ".tmp-" + std::to_string(::getpid()) + "-"));
    EXPECT_TRUE(fs::is_directory(s));
    EXPECT_TRUE(fs::is_empty(s));
  }
  EXPECT_FALSE(fs::exists(final_dir));
}

TEST(MakeStagingDirectoryTest, MissingParentIsNotFoundNamingIt) {
  ScratchDir scratch;
  const absl::StatusOr<std::string> s = MakeStagingDirectory(scratch.Sub("absent/model"));
  EXPECT_EQ(s.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(s.status().message()), HasSubstr(scratch.Sub("absent")));
  EXPECT_TRUE(scratch.Entries().empty());
}

TEST(PublishDirectoryTest, PublishesANewDirectory) {
  ScratchDir scratch;
  const std::string final_dir = scratch.Sub("v1");
  const std::string staging = MakeStagingDirectory(final_dir).value();
  ASSERT_TRUE(WriteFileAtomically(staging + "/weights.bin", "w1").ok());
  fs::create_directory(staging + "/nested");
  ASSERT_TRUE(WriteFileAtomically(staging + "/nested/x", "x").ok());
  ASSERT_TRUE(PublishDirectory(staging, final_dir).ok());
  EXPECT_EQ(Contents(final_dir + "/weights.bin"), "w1");
  EXPECT_EQ(Contents(final_dir + "/nested/x"), "x");
  EXPECT_EQ(scratch.Entries(), std::vector<std::string>{"v1"});
}

TEST(PublishDirectoryTest, ReplacesAnExistingDirectoryWhole) {
  ScratchDir scratch;
  const std::string final_dir = scratch.Sub("v1");
  fs::create_directory(final_dir);
  ASSERT_TRUE(WriteFileAtomically(final_dir + "/weights.bin", "old").ok());
  ASSERT_TRUE(WriteFileAtomically(final_dir + "/only-in-old", "stale").ok());
  const std::string staging = MakeStagingDirectory(final_dir).value();
  ASSERT_TRUE(WriteFileAtomically(staging + "/weights.bin", "new").ok());
  ASSERT_TRUE(PublishDirectory(staging, final_dir).ok());
  EXPECT_EQ(Contents(final_dir + "/weights.bin"), "new");
  EXPECT_FALSE(fs::exists(final_dir + "/only-in-old"));
  // Neither the staging directory nor the moved-aside old version is left behind.
  EXPECT_EQ(scratch.Entries(), std::vector<std::string>{"v1"});
}

TEST(PublishDirectoryNoReplaceTest, PublishesNewAndNeverReplaces) {
  ScratchDir scratch;
  const std::string final_dir = scratch.Sub("v1");
  std::string staging = MakeStagingDirectory(final_dir).value();
  ASSERT_TRUE(WriteFileAtomically(staging + "/weights.bin", "first").ok());
  ASSERT_TRUE(PublishDirectoryNoReplace(staging, final_dir).ok());
  EXPECT_EQ(Contents(final_dir + "/weights.bin"), "first");

  staging = MakeStagingDirectory(final_dir).value();
  ASSERT_TRUE(WriteFileAtomically(staging + "/weights.bin", "second").ok());
  const absl::Status s = PublishDirectoryNoReplace(staging, final_dir);
  EXPECT_TRUE(absl::IsAlreadyExists(s)) << s;
  EXPECT_EQ(Contents(final_dir + "/weights.bin"), "first");
  EXPECT_EQ(Contents(staging + "/weights.bin"), "second");  // left for the caller

  // Not even an empty directory (which plain rename(2) would replace) is replaced.
  const std::string empty_dir = scratch.Sub("v2");
  fs::create_directory(empty_dir);
  EXPECT_TRUE(absl::IsAlreadyExists(PublishDirectoryNoReplace(staging, empty_dir)));
  EXPECT_TRUE(fs::is_empty(empty_dir));
}

TEST(PublishDirectoryTest, MissingStagingFailsBeforeTouchingTheTarget) {
  ScratchDir scratch;
  const std::string final_dir = scratch.Sub("v1");
  fs::create_directory(final_dir);
  ASSERT_TRUE(WriteFileAtomically(final_dir + "/weights.bin", "old").ok());
  // A staging directory that does not exist: the fsync pass fails before anything is moved.
  EXPECT_FALSE(PublishDirectory(scratch.Sub("v1.tmp-gone"), final_dir).ok());
  EXPECT_EQ(Contents(final_dir + "/weights.bin"), "old");
  EXPECT_EQ(scratch.Entries(), std::vector<std::string>{"v1"});
}

TEST(PublishDirectoryTest, FailedRenamePutsTheOldDirectoryBack) {
  ScratchDir scratch;
  // A directory cannot be renamed into itself (EINVAL), which fails the second rename after the target has
  // already been moved aside.
  const std::string staging = scratch.Sub("outer");
  const std::string final_dir = staging + "/v1";
  fs::create_directories(final_dir);
  ASSERT_TRUE(WriteFileAtomically(final_dir + "/weights.bin", "old").ok());
  EXPECT_FALSE(PublishDirectory(staging, final_dir).ok());
  EXPECT_EQ(Contents(final_dir + "/weights.bin"), "old");
  std::vector<std::string> inside;
  for (const auto& e : fs::directory_iterator(staging)) inside.push_back(e.path().filename().string());
  EXPECT_EQ(inside, std::vector<std::string>{"v1"});
}

TEST(PublishDirectoryTest, MissingParentOfTheTargetFailsAndKeepsTheStaging) {
  ScratchDir scratch;
  const std::string staging = MakeStagingDirectory(scratch.Sub("v1")).value();
  ASSERT_TRUE(WriteFileAtomically(staging + "/weights.bin", "w").ok());
  const absl::Status s = PublishDirectory(staging, scratch.Sub("absent/v1"));
  EXPECT_EQ(s.code(), absl::StatusCode::kNotFound) << s;
  EXPECT_EQ(Contents(staging + "/weights.bin"), "w");
}

TEST(RemoveDirectoryRecursivelyTest, RemovesATreeAndAcceptsAMissingPath) {
  ScratchDir scratch;
  const std::string dir = scratch.Sub("tree");
  fs::create_directories(dir + "/a/b");
  ASSERT_TRUE(WriteFileAtomically(dir + "/a/b/f", "f").ok());
  EXPECT_TRUE(RemoveDirectoryRecursively(dir).ok());
  EXPECT_FALSE(fs::exists(dir));
  EXPECT_TRUE(RemoveDirectoryRecursively(dir).ok());
}

}  // namespace
}  // namespace meshae
