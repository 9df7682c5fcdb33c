#include "core/distributed/sharded_work.h"

#include <cstring>

#include <spdlog/spdlog.h>

#include "absl/strings/str_cat.h"
#include "core/common/binary_io.h"
#include "core/common/status_macros.h"
#include "core/distributed/data_parallel.h"

namespace meshae::distributed {
namespace {

// How many of `count` items rank `rank` of `world` does (items rank, rank + world, ...).
int64_t ItemsOfRank(int64_t count, int rank, int world) { return count > rank ? (count - rank + world - 1) / world : 0; }

// A rank's results as one buffer, and back: length-prefixed strings (core/common/binary_io.h).
std::string PackResults(const std::vector<std::string>& results) {
  ByteWriter writer;
  for (const std::string& r : results) writer.PutString(r);
  return writer.Release();
}

absl::StatusOr<std::vector<std::string>> UnpackResults(std::string_view packed, int64_t expected, int rank) {
  ByteReader reader(packed);
  std::vector<std::string> results(expected);
  for (std::string& r : results) {
    if (absl::Status s = reader.GetString(r, packed.size()); !s.ok()) {
      return absl::InternalError(absl::StrCat("the results rank ", rank, " sent: ", s.message()));
    }
  }
  if (reader.remaining() != 0) {
    return absl::InternalError(absl::StrCat("rank ", rank, " sent more than its ", expected, " results"));
  }
  return results;
}

}  // namespace

bool DoesItem(const DataParallelGroup* group, int64_t i) {
  return group == nullptr || i % group->world_size() == group->rank();
}

int64_t ItemsOfThisRank(const DataParallelGroup* group, int64_t count) {
  return group == nullptr ? count : ItemsOfRank(count, group->rank(), group->world_size());
}

absl::Status ForEachItemAcrossRanks(DataParallelGroup* group, int64_t count,
                                    const std::function<absl::Status(int64_t)>& work, const std::string& what) {
  absl::Status local;
  for (int64_t i = 0; i < count && local.ok(); ++i) {
    if (DoesItem(group, i)) local = work(i);
  }
  return AllRanksOk(group, local, what);
}

absl::StatusOr<std::vector<std::string>> ComputeItemsAcrossRanks(
    DataParallelGroup* group, int64_t count, const std::function<absl::StatusOr<std::string>(int64_t)>& compute,
    const std::string& what) {
  std::vector<std::string> mine;
  mine.reserve(ItemsOfThisRank(group, count));
  absl::Status local;
  for (int64_t i = 0; i < count && local.ok(); ++i) {
    if (!DoesItem(group, i)) continue;
    absl::StatusOr<std::string> result = compute(i);
    if (result.ok()) {
      mine.push_back(*std::move(result));
    } else {
      local = result.status();
    }
  }
  // Agree on success before anything large travels: a failed rank's partial results are never sent.
  MESHAE_RETURN_IF_ERROR(AllRanksOk(group, local, what));
  if (group == nullptr) return mine;
  MESHAE_ASSIGN_OR_RETURN(const std::vector<std::string> gathered, group->AllGather(PackResults(mine), what));
  const int w = group->world_size();
  std::vector<std::string> results(count);
  for (int r = 0; r < w; ++r) {
    const int64_t expected = ItemsOfRank(count, r, w);
    MESHAE_ASSIGN_OR_RETURN(std::vector<std::string> theirs, UnpackResults(gathered[r], expected, r));
    for (int64_t k = 0; k < expected; ++k) results[r + k * w] = std::move(theirs[k]);
  }
  return results;
}

void WarnIfOperatorsRecomputed(const DataParallelGroup* group, int64_t recomputed, const std::string& directory,
                               const std::string& what) {
  if (group == nullptr || recomputed <= 0) return;
  spdlog::warn("rank {}: computed {} operators of {} that another rank computed: the ranks do not share the operator "
               "cache directory '{}' (give every rank the same --operator-cache to compute each shape once)",
               group->rank(), recomputed, what, directory.empty() ? "(memory only)" : directory);
}

static_assert(sizeof(int) == sizeof(int32_t), "point maps travel as int32");

std::string PackIndices(const std::vector<std::vector<int>>& arrays) {
  ByteWriter writer;
  for (const std::vector<int>& a : arrays) writer.PutArray(a.data(), a.size());
  return writer.Release();
}

absl::StatusOr<std::vector<std::vector<int>>> UnpackIndices(std::string_view bytes, size_t arrays) {
  ByteReader reader(bytes);
  std::vector<std::vector<int>> out(arrays);
  for (std::vector<int>& a : out) {
    if (absl::Status s = reader.GetVector(a, bytes.size() / sizeof(int)); !s.ok()) {
      return absl::DataLossError(absl::StrCat("point maps of ", bytes.size(), " bytes: ", s.message()));
    }
  }
  if (reader.remaining() != 0) {
    return absl::DataLossError(absl::StrCat("point maps of ", bytes.size(), " bytes: ", reader.remaining(),
                                            " bytes after the ", arrays, " maps"));
  }
  return out;
}

}  // namespace meshae::distributed
