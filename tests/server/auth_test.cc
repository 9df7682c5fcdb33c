#include "server/auth.h"

#include <cstdio>
#include <fstream>

#include <gtest/gtest.h>

namespace meshae::server {
namespace {

TEST(AuthTest, ConstantTimeEquals) {
  EXPECT_TRUE(ConstantTimeEquals("abc", "abc"));
  EXPECT_TRUE(ConstantTimeEquals("", ""));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abd"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abcd"));
  EXPECT_FALSE(ConstantTimeEquals("abcd", "abc"));
  EXPECT_FALSE(ConstantTimeEquals("", "a"));
}

TEST(AuthTest, TokenFileIsTrimmedAndMustNotBeEmpty) {
  const std::string path = testing::TempDir() + "/meshae_token_test";
  {
    std::ofstream(path) << "  secret\n";
  }
  auto token = ReadTokenFile(path);
  ASSERT_TRUE(token.ok()) << token.status();
  EXPECT_EQ(*token, "secret");
  {
    std::ofstream(path) << " \n\t";
  }
  EXPECT_EQ(ReadTokenFile(path).status().code(), absl::StatusCode::kInvalidArgument);
  std::remove(path.c_str());
  EXPECT_EQ(ReadTokenFile(path).status().code(), absl::StatusCode::kNotFound);
}

TEST(AuthTest, DisabledWithoutToken) { EXPECT_FALSE(BearerAuth().enabled()); }

}  // namespace
}  // namespace meshae::server
