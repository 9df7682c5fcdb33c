// The matcher's epoch groups: every shape of a category with a partner is in exactly one group per epoch (a last
// group of one gets a second shape of its category), categories never mix, and the groups follow the seed.
#include "core/model/matcher_training.h"

#include <gtest/gtest.h>

#include <map>
#include <set>

namespace meshae {
namespace {

TEST(MatcherEpochGroupsTest, EveryShapeOncePerEpochWithinItsCategory) {
  const std::vector<std::string> categories = {"cat", "dog", "cat", "cat", "dog", "cat", "cat", "lonely", "dog"};
  for (int size : {2, 3, 4}) {
    std::mt19937_64 generator(11);
    const std::vector<std::vector<int>> groups = MatcherEpochGroups(categories, size, generator);
    std::map<int, int> seen;
    for (const std::vector<int>& g : groups) {
      ASSERT_GE(g.size(), 2u);
      ASSERT_LE(static_cast<int>(g.size()), size == 2 ? 2 : size);
      const std::set<int> distinct(g.begin(), g.end());
      EXPECT_EQ(distinct.size(), g.size()) << "a group repeats a shape";
      for (int i : g) EXPECT_EQ(categories[i], categories[g.front()]) << "a group mixes categories";
      for (int i : g) ++seen[i];
    }
    for (int i = 0; i < static_cast<int>(categories.size()); ++i) {
      if (categories[i] == "lonely") {
        EXPECT_EQ(seen.count(i), 0u) << "a category of one shape has no pair";
      } else {
        EXPECT_GE(seen[i], 1) << i;
        EXPECT_LE(seen[i], 2) << i;  // once, or once more as the partner of a last group of one
      }
    }
  }
  std::mt19937_64 a(3), b(3), c(4);
  EXPECT_EQ(MatcherEpochGroups(categories, 3, a), MatcherEpochGroups(categories, 3, b));
  EXPECT_NE(MatcherEpochGroups(categories, 3, a), MatcherEpochGroups(categories, 3, c));
}

TEST(MatcherTrainingOptionsTest, OutOfRangeOptionsAreNamed) {
  MatcherTrainingOptions o;
  EXPECT_TRUE(CheckMatcherTrainingOptions(o).ok());
  o.shapes_per_step = 17;
  EXPECT_NE(CheckMatcherTrainingOptions(o).message().find("shapes_per_step"), std::string::npos);
  o = {};
  o.gradient_clip = -1;
  EXPECT_NE(CheckMatcherTrainingOptions(o).message().find("gradient_clip"), std::string::npos);
  o = {};
  o.loss.coupling_temperature = 0;
  EXPECT_NE(CheckMatcherTrainingOptions(o).message().find("coupling_temperature"), std::string::npos);
  o = {};
  o.resume = true;
  EXPECT_FALSE(CheckMatcherTrainingOptions(o).ok());
}

}  // namespace
}  // namespace meshae
