// Work split across ranks (core/distributed/sharded_work.h), three ranks on loopback threads: every item is done
// exactly once in the group and by rank i mod W, every rank gets every result in item order, a failing item stops
// every rank with a message naming the rank and the item's error, and without a group everything runs here.
#include "core/distributed/sharded_work.h"

#include <array>
#include <atomic>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/strings/str_cat.h"
#include "core/distributed/data_parallel.h"
#include "tests/testing/rank_threads.h"

namespace meshae::distributed {
namespace {

using ::testing::HasSubstr;

constexpr int kWorld = 3;
constexpr int kItems = 10;  // not a multiple of the world size: rank 0 does one more than the others

TEST(ShardedWorkTest, EachItemRunsOnceInTheGroupOnRankIModW) {
  std::array<std::atomic<int>, kItems> runs{};
  std::array<std::atomic<int>, kItems> runner{};
  const std::vector<absl::Status> results =
      testing::RunOnRanks(kWorld, [&](const std::shared_ptr<DataParallelGroup>& group) {
        EXPECT_EQ(ItemsOfThisRank(group.get(), kItems), group->rank() == 0 ? 4 : 3);
        return ForEachItemAcrossRanks(
            group.get(), kItems,
            [&](int64_t i) {
              ++runs[i];
              runner[i] = group->rank();
              return absl::OkStatus();
            },
            "counting");
      });
  for (const absl::Status& s : results) ASSERT_TRUE(s.ok()) << s;
  for (int i = 0; i < kItems; ++i) {
    EXPECT_EQ(runs[i].load(), 1) << "item " << i;
    EXPECT_EQ(runner[i].load(), i % kWorld) << "item " << i;
  }
}

TEST(ShardedWorkTest, EveryRankGetsEveryResultInItemOrder) {
  std::vector<std::vector<std::string>> got(kWorld);
  const std::vector<absl::Status> results =
      testing::RunOnRanks(kWorld, [&](const std::shared_ptr<DataParallelGroup>& group) -> absl::Status {
        absl::StatusOr<std::vector<std::string>> all = ComputeItemsAcrossRanks(
            group.get(), kItems,
            [&](int64_t i) -> absl::StatusOr<std::string> {
              // Results of different sizes, one empty, and bytes a string would stop at.
              std::string r = absl::StrCat("item ", i, " by rank ", group->rank());
              if (i == 4) r.clear();
              if (i == 7) r += std::string(3, '\0') + std::string(100000, 'x');
              return r;
            },
            "results");
        if (!all.ok()) return all.status();
        got[group->rank()] = *std::move(all);
        return absl::OkStatus();
      });
  for (const absl::Status& s : results) ASSERT_TRUE(s.ok()) << s;
  for (int r = 0; r < kWorld; ++r) {
    ASSERT_EQ(got[r].size(), static_cast<size_t>(kItems)) << "rank " << r;
    for (int i = 0; i < kItems; ++i) {
      std::string expected = absl::StrCat("item ", i, " by rank ", i % kWorld);
      if (i == 4) expected.clear();
      if (i == 7) expected += std::string(3, '\0') + std::string(100000, 'x');
      EXPECT_EQ(got[r][i], expected) << "rank " << r << ", item " << i;
    }
  }
}

TEST(ShardedWorkTest, AFailingItemStopsEveryRankNamingTheRankAndTheError) {
  for (const bool compute : {false, true}) {
    std::atomic<int> after_failure{0};
    const std::vector<absl::Status> results =
        testing::RunOnRanks(kWorld, [&](const std::shared_ptr<DataParallelGroup>& group) -> absl::Status {
          const auto work = [&](int64_t i) -> absl::Status {
            if (i == 4) return absl::DataLossError("shape 'broken' is not a mesh");  // rank 1's second item
            if (group->rank() == 1 && i > 4) ++after_failure;
            return absl::OkStatus();
          };
          if (!compute) return ForEachItemAcrossRanks(group.get(), kItems, work, "the operators");
          return ComputeItemsAcrossRanks(
                     group.get(), kItems,
                     [&](int64_t i) -> absl::StatusOr<std::string> {
                       if (absl::Status s = work(i); !s.ok()) return s;
                       return std::string("ok");
                     },
                     "the maps")
              .status();
        });
    EXPECT_TRUE(absl::IsDataLoss(results[1])) << results[1];  // the failed rank keeps its own error
    for (int r : {0, 2}) {
      EXPECT_TRUE(absl::IsAborted(results[r])) << results[r];
      EXPECT_THAT(results[r].message(), HasSubstr("rank 1"));
      EXPECT_THAT(results[r].message(), HasSubstr("shape 'broken' is not a mesh"));
      EXPECT_THAT(results[r].message(), HasSubstr(compute ? "the maps" : "the operators"));
    }
    EXPECT_EQ(after_failure.load(), 0) << "rank 1 went on after its failed item";
  }
}

TEST(ShardedWorkTest, FewerItemsThanRanksLeaveSomeRanksWithNothingToSend) {
  for (const int items : {0, 2}) {
    std::vector<std::vector<std::string>> got(kWorld);
    const std::vector<absl::Status> results =
        testing::RunOnRanks(kWorld, [&](const std::shared_ptr<DataParallelGroup>& group) -> absl::Status {
          EXPECT_EQ(ItemsOfThisRank(group.get(), items), group->rank() < items ? 1 : 0);
          absl::StatusOr<std::vector<std::string>> all = ComputeItemsAcrossRanks(
              group.get(), items,
              [&](int64_t i) -> absl::StatusOr<std::string> { return absl::StrCat(i, "@", group->rank()); },
              "results");
          if (!all.ok()) return all.status();
          got[group->rank()] = *std::move(all);
          return absl::OkStatus();
        });
    for (int r = 0; r < kWorld; ++r) {
      ASSERT_TRUE(results[r].ok()) << items << " items, rank " << r << ": " << results[r];
      std::vector<std::string> expected;
      for (int i = 0; i < items; ++i) expected.push_back(absl::StrCat(i, "@", i));
      EXPECT_EQ(got[r], expected) << items << " items, rank " << r;
    }
  }
}

TEST(ShardedWorkTest, WithoutAGroupEveryItemRunsHere) {
  int runs = 0;
  ASSERT_TRUE(ForEachItemAcrossRanks(
                  nullptr, kItems, [&](int64_t) { return ++runs, absl::OkStatus(); }, "counting")
                  .ok());
  EXPECT_EQ(runs, kItems);
  absl::StatusOr<std::vector<std::string>> all = ComputeItemsAcrossRanks(
      nullptr, 3, [](int64_t i) -> absl::StatusOr<std::string> { return std::to_string(i); }, "results");
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(*all, (std::vector<std::string>{"0", "1", "2"}));
  EXPECT_TRUE(DoesItem(nullptr, 5));
  EXPECT_EQ(ItemsOfThisRank(nullptr, 7), 7);
  const absl::Status failed =
      ForEachItemAcrossRanks(nullptr, 2, [](int64_t) { return absl::NotFoundError("gone"); }, "x");
  EXPECT_TRUE(absl::IsNotFound(failed)) << failed;
}

TEST(ShardedWorkTest, PointMapsRoundTripAndTruncatedBytesAreRefused) {
  const std::vector<int> map = {0, 5, 2147483647, 3, 0};
  const std::vector<int> other = {7, 1};
  absl::StatusOr<std::vector<std::vector<int>>> back = UnpackIndices(PackIndices({map, other}), 2);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(*back, (std::vector<std::vector<int>>{map, other}));
  EXPECT_TRUE(UnpackIndices(PackIndices({{}}), 1).ok());
  const std::string bytes = PackIndices({map});
  const auto cut = UnpackIndices(std::string_view(bytes).substr(0, bytes.size() - 1), 1);
  EXPECT_TRUE(absl::IsDataLoss(cut.status())) << cut.status();
  EXPECT_THAT(cut.status().message(), HasSubstr("27 bytes"));
  const auto extra = UnpackIndices(bytes + "x", 1);
  EXPECT_TRUE(absl::IsDataLoss(extra.status())) << extra.status();
  EXPECT_THAT(extra.status().message(), HasSubstr("1 bytes after"));
  EXPECT_TRUE(absl::IsDataLoss(UnpackIndices(bytes, 2).status())) << "a second map that is not there";
}

}  // namespace
}  // namespace meshae::distributed
