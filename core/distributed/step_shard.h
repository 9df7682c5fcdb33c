// How a data-parallel step splits its items (examples, or shape groups for the matcher) across ranks
// (docs/design.md section 14). Every rank shuffles the epoch's items with the same seed; step s takes the next
// `per_rank_batch x world_size` of them, and rank r the r-th run of `per_rank_batch` within those. So a step of
// W ranks with batch b sees exactly the items that one rank with batch W x b would see in that step, and the
// gradient, averaged over the step's items, is the same up to rounding. The last step of an epoch may be short:
// some ranks then get fewer items, or none, and the average divides by the step's true count.
#pragma once

#include <algorithm>
#include <cstdint>

namespace meshae::distributed {

struct StepShard {
  int64_t begin = 0;  // this rank's positions in the epoch's order: [begin, end)
  int64_t end = 0;
  int64_t step_items = 0;  // items of the whole step over every rank (the divisor of the average)
};

inline int64_t StepsPerEpoch(int64_t items, int per_rank_batch, int world_size) {
  const int64_t per_step = static_cast<int64_t>(per_rank_batch) * world_size;
  return per_step > 0 ? (items + per_step - 1) / per_step : 0;
}

inline StepShard ShardOfStep(int64_t items, int per_rank_batch, int world_size, int rank, int64_t step) {
  const int64_t per_step = static_cast<int64_t>(per_rank_batch) * world_size;
  const int64_t step_begin = step * per_step;
  const int64_t step_end = std::min(items, step_begin + per_step);
  StepShard shard;
  shard.step_items = std::max<int64_t>(0, step_end - step_begin);
  shard.begin = std::min(step_end, step_begin + static_cast<int64_t>(rank) * per_rank_batch);
  shard.end = std::min(step_end, shard.begin + per_rank_batch);
  return shard;
}

// The seed of everything random about one item of one epoch (its augmentation, dropout, loss subsets), from the
// run's seed, the epoch and the item's position in the epoch's order: independent of which rank draws it, so the
// rank layout does not change the training, and of what came before, so a resumed run repeats its epochs.
inline uint64_t ItemSeed(uint64_t seed, int epoch, int64_t position) {
  uint64_t z = seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(epoch) * 0xBF58476D1CE4E5B9ull +
               static_cast<uint64_t>(position) * 0x94D049BB133111EBull + 0x2545F4914F6CDD1Dull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;  // SplitMix64's finaliser
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace meshae::distributed
