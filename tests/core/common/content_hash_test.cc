#include "core/common/content_hash.h"

#include <string>

#include <gtest/gtest.h>

namespace meshae {
namespace {

TEST(ContentHashTest, ChunkingDoesNotChangeTheHash) {
  const std::string text = "the quick brown fox jumps over the lazy dog";
  ContentHasher chunked;
  chunked.Update(text.substr(0, 7));
  chunked.Update(text.substr(7));
  EXPECT_EQ(chunked.Finish(), HashBytes(text.data(), text.size()));
}

TEST(ContentHashTest, DifferentBytesGiveDifferentHashes) {
  const std::string a = "mesh-a", b = "mesh-b";
  EXPECT_NE(HashBytes(a.data(), a.size()), HashBytes(b.data(), b.size()));
}

TEST(ContentHashTest, HexHas32Digits) {
  const std::string a = "x";
  const std::string hex = HashBytes(a.data(), a.size()).Hex();
  EXPECT_EQ(hex.size(), 32u);
  EXPECT_EQ(hex.find_first_not_of("0123456789abcdef"), std::string::npos);
}

}  // namespace
}  // namespace meshae
