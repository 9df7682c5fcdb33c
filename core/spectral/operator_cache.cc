#include "core/spectral/operator_cache.h"

#include <sys/stat.h>

#include <cerrno>
#include <chrono>
#include <cstring>

#include "core/common/file_util.h"
#include "core/common/status_macros.h"
#include "spdlog/spdlog.h"

namespace meshae {
namespace {

bool SameMesh(const TriMesh& a, const TriMesh& b) {
  return a.V.rows() == b.V.rows() && a.F.rows() == b.F.rows() &&
         std::memcmp(a.V.data(), b.V.data(), sizeof(double) * a.V.size()) == 0 &&
         std::memcmp(a.F.data(), b.F.data(), sizeof(int) * a.F.size()) == 0;
}

bool Matches(const MeshOperators& ops, const MeshOperatorOptions& options) {
  return ops.k() == options.k_eig && (ops.frames.normals.rows() > 0) == options.compute_gradients;
}

}  // namespace

OperatorCache::OperatorCache(OperatorCacheOptions options) : options_(std::move(options)) {
  if (!options_.disk_directory.empty()) {
    if (::mkdir(options_.disk_directory.c_str(), 0755) != 0 && errno != EEXIST) {
      spdlog::warn("operator cache: cannot create {}: {}; disk tier disabled for writes", options_.disk_directory,
                   std::strerror(errno));
    }
  }
}

std::string OperatorCache::DiskPath(const std::string& key) const {
  return options_.disk_directory + "/" + key + ".ops";
}

absl::StatusOr<std::shared_ptr<const MeshOperators>> OperatorCache::GetOrCompute(const TriMesh& mesh,
                                                                                const MeshOperatorOptions& options) {
  const std::string key = MeshOperatorKey(mesh, options).Hex();
  std::promise<Result> promise;
  for (;;) {
    std::unique_lock<std::mutex> lock(mutex_);
    auto it = entries_.find(key);
    if (it != entries_.end()) {
      if (SameMesh(*it->second.mesh, mesh) && Matches(*it->second.ops, options)) {
        ++stats_.memory_hits;
        lru_.splice(lru_.begin(), lru_, it->second.lru);
        return it->second.ops;
      }
      ++stats_.rejected_entries;  // a hash collision: drop the entry and recompute
      stats_.memory_bytes -= it->second.bytes;
      lru_.erase(it->second.lru);
      entries_.erase(it);
    }
    auto flight = in_flight_.find(key);
    if (flight == in_flight_.end()) {
      in_flight_.emplace(key, promise.get_future().share());
      break;  // this caller computes
    }
    std::shared_future<Result> pending = flight->second;
    lock.unlock();
    // Waiting for another caller's computation: this caller's own cancellation still ends its wait.
    const CancelCheck& cancel = options.eigensolver.cancel;
    while (pending.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
      MESHAE_RETURN_IF_ERROR(CheckCancel(cancel));
    }
    const Result& r = pending.get();
    // Errors are shared as they are, except the other caller's cancellation: this one computes again then. A
    // success is looked up again above, where it is verified against this mesh.
    if (!r.ok()) {
      const bool others_cancellation = absl::IsCancelled(r.status()) || absl::IsDeadlineExceeded(r.status());
      if (others_cancellation && CheckCancel(cancel).ok()) continue;
      return r.status();
    }
  }
  Result result = Load(key, mesh, options);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (result.ok()) InsertLocked(key, mesh, *result);
    in_flight_.erase(key);
  }
  promise.set_value(result);
  return result;
}

absl::StatusOr<std::shared_ptr<const MeshOperators>> OperatorCache::Load(const std::string& key, const TriMesh& mesh,
                                                                         const MeshOperatorOptions& options) {
  if (!options_.disk_directory.empty()) {
    const std::string path = DiskPath(key);
    absl::StatusOr<std::string> bytes = ReadFileToString(path);
    if (bytes.ok()) {
      TriMesh stored;
      absl::StatusOr<MeshOperators> ops = DeserializeMeshOperators(*bytes, &stored);
      if (ops.ok() && SameMesh(stored, mesh) && Matches(*ops, options)) {
        std::lock_guard<std::mutex> lock(mutex_);
        ++stats_.disk_hits;
        return std::make_shared<const MeshOperators>(std::move(*ops));
      }
      spdlog::warn("operator cache: discarding {}: {}", path,
                   ops.ok() ? std::string("it describes another mesh or other options")
                            : std::string(ops.status().message()));
      std::lock_guard<std::mutex> lock(mutex_);
      ++stats_.rejected_entries;
    } else if (!absl::IsNotFound(bytes.status())) {
      spdlog::warn("operator cache: cannot read {}: {}", path, std::string(bytes.status().message()));
    }
  }
  absl::StatusOr<MeshOperators> ops = ComputeMeshOperators(mesh, options);
  if (!ops.ok()) return ops.status();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++stats_.misses;
  }
  if (!options_.disk_directory.empty()) {
    absl::Status written = WriteFileAtomically(DiskPath(key), SerializeMeshOperators(mesh, *ops));
    if (!written.ok()) spdlog::warn("operator cache: {}", std::string(written.message()));
  }
  return std::make_shared<const MeshOperators>(std::move(*ops));
}

void OperatorCache::InsertLocked(const std::string& key, const TriMesh& mesh,
                                 std::shared_ptr<const MeshOperators> ops) {
  const size_t bytes = ops->ApproximateBytes() + sizeof(double) * mesh.V.size() + sizeof(int) * mesh.F.size();
  if (bytes > options_.max_memory_bytes || entries_.count(key)) return;
  while (stats_.memory_bytes + bytes > options_.max_memory_bytes && !lru_.empty()) {
    const std::string victim = lru_.back();
    lru_.pop_back();
    auto it = entries_.find(victim);
    stats_.memory_bytes -= it->second.bytes;
    entries_.erase(it);
    ++stats_.evictions;
  }
  lru_.push_front(key);
  Entry entry{std::make_shared<const TriMesh>(mesh), std::move(ops), bytes, lru_.begin()};
  entries_.emplace(key, std::move(entry));
  stats_.memory_bytes += bytes;
}

OperatorCacheStats OperatorCache::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  OperatorCacheStats s = stats_;
  s.memory_entries = entries_.size();
  return s;
}

void OperatorCache::ClearMemory() {
  std::lock_guard<std::mutex> lock(mutex_);
  entries_.clear();
  lru_.clear();
  stats_.memory_bytes = 0;
}

}  // namespace meshae
