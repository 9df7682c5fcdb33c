// Work split across the ranks of a data-parallel group (docs/design.md section 14), so that what every rank needs
// before training (a shape's operators, the point maps of the map network, an example's maps to its template) is
// computed once in the group rather than once per rank: item i is done by rank i mod W.
//
// Two shapes of sharing: ForEachItemAcrossRanks for work whose result every rank then finds elsewhere (the
// operator cache's disk tier, a directory the ranks share), ComputeItemsAcrossRanks for results that travel back
// through the rendezvous store (point maps: kilobytes per item). Without a group both run every item here, so a
// caller has one code path. No LibTorch in this header: the basis builder and the kinds' trainers include it.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace meshae::distributed {

class DataParallelGroup;  // core/distributed/data_parallel.h

// Every rank's status of a local stage (a checkpoint write, reading the shapes after a sharded stage): OK when all
// are; otherwise this rank's error, or Aborted naming the ranks that failed and why. Without a group: `local`.
// Every rank must call it at the same point, which is what keeps one rank's early return from leaving the others
// waiting in their next collective.
absl::Status AllRanksOk(DataParallelGroup* group, const absl::Status& local, const std::string& what);

// Whether this rank does item `i` of a sharded loop (every item without a group).
bool DoesItem(const DataParallelGroup* group, int64_t i);
// How many of `count` items this rank does.
int64_t ItemsOfThisRank(const DataParallelGroup* group, int64_t count);

// work(i) for this rank's items, in order, stopping at this rank's first error. Then every rank returns the same
// verdict: OK when every rank's items succeeded; otherwise this rank's own error, or Aborted naming the ranks that
// failed and why. `what` names the stage in errors.
absl::Status ForEachItemAcrossRanks(DataParallelGroup* group, int64_t count,
                                    const std::function<absl::Status(int64_t)>& work, const std::string& what);

// compute(i) for this rank's items; every item's result on every rank, in item order. Errors as above.
absl::StatusOr<std::vector<std::string>> ComputeItemsAcrossRanks(
    DataParallelGroup* group, int64_t count, const std::function<absl::StatusOr<std::string>(int64_t)>& compute,
    const std::string& what);

// After a stage that read from the shared cache what other ranks computed: `recomputed` (this rank's cache misses
// there) above zero means the ranks do not share the operator cache directory, which costs the sharding's saving
// but nothing else; logged as a warning naming the directory.
void WarnIfOperatorsRecomputed(const DataParallelGroup* group, int64_t recomputed, const std::string& directory,
                               const std::string& what);

// Arrays of vertex indices (point maps) as one item's bytes for ComputeItemsAcrossRanks, and back
// (core/common/binary_io.h). Unpack wants exactly `arrays` arrays and nothing after them; anything else
// (truncated, oversized) is DataLoss.
std::string PackIndices(const std::vector<std::vector<int>>& arrays);
absl::StatusOr<std::vector<std::vector<int>>> UnpackIndices(std::string_view bytes, size_t arrays);

}  // namespace meshae::distributed
