// The ranks of a step together take exactly the items one process with the combined batch would take, each once,
// also in a short last step; item seeds depend on the position only.
#include "core/distributed/step_shard.h"

#include <set>
#include <vector>

#include <gtest/gtest.h>

namespace meshae::distributed {
namespace {

TEST(StepShardTest, RanksTogetherCoverWhatOneProcessWithTheirCombinedBatchCovers) {
  for (int64_t items : {1, 5, 9, 16, 17}) {
    for (int world : {1, 2, 3, 4}) {
      for (int batch : {1, 2, 3}) {
        const int64_t steps = StepsPerEpoch(items, batch, world);
        EXPECT_EQ(steps, StepsPerEpoch(items, batch * world, 1));
        std::vector<int> seen(items, 0);
        for (int64_t step = 0; step < steps; ++step) {
          const StepShard single = ShardOfStep(items, batch * world, 1, 0, step);
          std::set<int64_t> union_of_ranks;
          for (int rank = 0; rank < world; ++rank) {
            const StepShard s = ShardOfStep(items, batch, world, rank, step);
            EXPECT_EQ(s.step_items, single.step_items);
            EXPECT_LE(s.end - s.begin, batch);
            for (int64_t p = s.begin; p < s.end; ++p) {
              union_of_ranks.insert(p);
              ++seen[p];
            }
          }
          EXPECT_EQ(static_cast<int64_t>(union_of_ranks.size()), single.end - single.begin);
          if (!union_of_ranks.empty()) {
            EXPECT_EQ(*union_of_ranks.begin(), single.begin);
            EXPECT_EQ(*union_of_ranks.rbegin(), single.end - 1);
          }
        }
        for (int count : seen) EXPECT_EQ(count, 1) << items << " items, " << world << " ranks, batch " << batch;
      }
    }
  }
}

TEST(StepShardTest, ShortLastStepLeavesLateRanksEmptyButCountsTheStep) {
  const StepShard rank1 = ShardOfStep(/*items=*/5, /*batch=*/2, /*world=*/2, /*rank=*/1, /*step=*/1);
  EXPECT_EQ(rank1.begin, rank1.end);
  EXPECT_EQ(rank1.step_items, 1);
  const StepShard rank0 = ShardOfStep(5, 2, 2, 0, 1);
  EXPECT_EQ(rank0.begin, 4);
  EXPECT_EQ(rank0.end, 5);
}

TEST(StepShardTest, ItemSeedsDifferByPositionEpochAndSeed) {
  std::set<uint64_t> seeds;
  for (uint64_t seed : {0, 1}) {
    for (int epoch : {1, 2}) {
      for (int64_t p = 0; p < 100; ++p) seeds.insert(ItemSeed(seed, epoch, p));
    }
  }
  EXPECT_EQ(seeds.size(), 400u);
  EXPECT_EQ(ItemSeed(3, 4, 5), ItemSeed(3, 4, 5));
}

}  // namespace
}  // namespace meshae::distributed
