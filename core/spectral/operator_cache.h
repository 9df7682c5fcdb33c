// A cache of MeshOperators keyed by a content hash of (V, F, options), so that a mesh sent twice (or a training
// mesh seen every epoch) is factored and eigensolved once.
//   - Memory tier: LRU, bounded in bytes.
//   - Disk tier (optional): one file per key in a directory, written atomically, checksummed; a corrupt or
//     foreign file is discarded and recomputed, never trusted.
//   - Every hit is verified against the mesh it is asked for (exact V and F), so a hash collision can only cost a
//     recomputation, never return another mesh's operators.
//   - Thread-safe; concurrent requests for the same key compute once and share the result.
#pragma once

#include <cstddef>
#include <cstdint>
#include <future>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>

#include "absl/status/statusor.h"
#include "core/spectral/mesh_operators.h"

namespace meshae {

struct OperatorCacheOptions {
  size_t max_memory_bytes = size_t{1} << 30;
  std::string disk_directory;  // empty: memory only
};

struct OperatorCacheStats {
  int64_t memory_hits = 0;
  int64_t disk_hits = 0;
  int64_t misses = 0;         // computed
  int64_t evictions = 0;
  int64_t rejected_entries = 0;  // disk files or entries that failed verification
  size_t memory_bytes = 0;
  size_t memory_entries = 0;
};

class OperatorCache {
 public:
  explicit OperatorCache(OperatorCacheOptions options = {});

  absl::StatusOr<std::shared_ptr<const MeshOperators>> GetOrCompute(const TriMesh& mesh,
                                                                   const MeshOperatorOptions& options = {});
  OperatorCacheStats stats() const;
  const OperatorCacheOptions& options() const { return options_; }
  void ClearMemory();

 private:
  struct Entry {
    std::shared_ptr<const TriMesh> mesh;  // for verification
    std::shared_ptr<const MeshOperators> ops;
    size_t bytes = 0;
    std::list<std::string>::iterator lru;
  };
  using Result = absl::StatusOr<std::shared_ptr<const MeshOperators>>;

  absl::StatusOr<std::shared_ptr<const MeshOperators>> Load(const std::string& key, const TriMesh& mesh,
                                                            const MeshOperatorOptions& options);
  std::string DiskPath(const std::string& key) const;
  void InsertLocked(const std::string& key, const TriMesh& mesh, std::shared_ptr<const MeshOperators> ops);

  const OperatorCacheOptions options_;
  mutable std::mutex mutex_;
  std::unordered_map<std::string, Entry> entries_;
  std::list<std::string> lru_;  // front: most recent
  std::unordered_map<std::string, std::shared_future<Result>> in_flight_;
  OperatorCacheStats stats_;
};

}  // namespace meshae
