// Where the ranks of a data-parallel training meet (docs/design.md section 14): the conventions of PyTorch's
// launchers and of Kubernetes training operators, so that a job started by torchrun, a Kubeflow PyTorchJob or an
// indexed Job finds its peers with no meshae-specific wiring. The environment gives WORLD_SIZE, RANK, MASTER_ADDR
// and MASTER_PORT; command-line flags override each. No LibTorch here: the group itself is data_parallel.h.
#pragma once

#include <functional>
#include <optional>
#include <string>

#include "absl/status/statusor.h"

namespace meshae::distributed {

inline constexpr int kMaxWorldSize = 4096;
inline constexpr int kDefaultMasterPort = 29500;  // PyTorch's default, so mixed launchers agree

struct RendezvousOptions {
  int world_size = 1;
  int rank = 0;
  std::string master_host = "127.0.0.1";  // rank 0 hosts the key-value store the group starts from
  int master_port = kDefaultMasterPort;
  // Every collective and every store operation gives up after this long; a rank that waits longer for a peer
  // fails with an error naming the peer (a vanished rank fails the others within this, not never).
  double timeout_seconds = 300;
  bool distributed() const { return world_size > 1; }
};

// What the command line said; unset fields come from the environment, then from the defaults.
struct RendezvousFlags {
  std::optional<int> world_size;
  std::optional<int> rank;
  std::optional<std::string> master;  // HOST:PORT, or HOST alone (the port then from MASTER_PORT or 29500)
  std::optional<double> timeout_seconds;
};

// Reads one environment variable; nullopt when unset. The default reads the process environment.
using EnvironmentLookup = std::function<std::optional<std::string>(const std::string& name)>;
EnvironmentLookup ProcessEnvironment();

// InvalidArgument naming the variable or flag for a value that is not a number, a world size outside
// [1, kMaxWorldSize], a rank outside [0, world size), a port outside [1, 65535], an empty host or a timeout that is
// not positive.
absl::StatusOr<RendezvousOptions> ResolveRendezvous(const RendezvousFlags& flags,
                                                    const EnvironmentLookup& environment = ProcessEnvironment());

}  // namespace meshae::distributed
