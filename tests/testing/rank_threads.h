// A data-parallel group on loopback inside one test process: `world` ranks, one thread each, every one joining the
// group and running the same body. For tests of what ranks do together; tests/core/distributed/rank_process.cc is
// the one for ranks that must die as processes.
#pragma once

#include <functional>
#include <memory>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "core/distributed/data_parallel.h"
#include "core/distributed/rendezvous.h"
#include "tests/testing/free_port.h"

namespace meshae::testing {

inline distributed::RendezvousOptions LoopbackRendezvous(int rank, int world, int port, double timeout = 20) {
  distributed::RendezvousOptions o;
  o.rank = rank;
  o.world_size = world;
  o.master_port = port;
  o.timeout_seconds = timeout;
  return o;
}

// Each rank's status: its body's, or the join's when it could not join.
inline std::vector<absl::Status> RunOnRanks(
    int world, const std::function<absl::Status(const std::shared_ptr<distributed::DataParallelGroup>&)>& body,
    double timeout = 20) {
  const int port = FreeLoopbackPort();
  std::vector<absl::Status> results(world);
  std::vector<std::thread> threads;
  for (int r = 0; r < world; ++r) {
    threads.emplace_back([&, r] {
      absl::StatusOr<std::shared_ptr<distributed::DataParallelGroup>> group =
          distributed::DataParallelGroup::Join(LoopbackRendezvous(r, world, port, timeout));
      results[r] = group.ok() ? body(*group) : group.status();
    });
  }
  for (std::thread& t : threads) t.join();
  return results;
}

}  // namespace meshae::testing
