// One rank of a data-parallel group as a process of its own, for the tests that need a rank to die the way a
// crashed or killed worker does (its sockets closed by the kernel, no goodbye):
//   rank_process RANK WORLD PORT TIMEOUT_SECONDS STEPS [DIE_AFTER_STEP]
// Joins the group on 127.0.0.1:PORT, sums a tensor STEPS times (printing "step N" after each), and exits with the
// group's error message and status 2 when a collective fails. With DIE_AFTER_STEP it _exits abruptly (status 9)
// after that step instead.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include <torch/torch.h>

#include "core/distributed/data_parallel.h"

int main(int argc, char** argv) {
  if (argc < 6) {
    std::fprintf(stderr, "usage: %s RANK WORLD PORT TIMEOUT_SECONDS STEPS [DIE_AFTER_STEP]\n", argv[0]);
    return 1;
  }
  meshae::distributed::RendezvousOptions options;
  options.rank = std::atoi(argv[1]);
  options.world_size = std::atoi(argv[2]);
  options.master_port = std::atoi(argv[3]);
  options.timeout_seconds = std::atof(argv[4]);
  const int steps = std::atoi(argv[5]);
  const int die_after = argc > 6 ? std::atoi(argv[6]) : -1;
  auto group = meshae::distributed::DataParallelGroup::Join(options);
  if (!group.ok()) {
    std::fprintf(stderr, "%s\n", std::string(group.status().message()).c_str());
    return 2;
  }
  std::printf("joined\n");
  std::fflush(stdout);
  for (int step = 1; step <= steps; ++step) {
    torch::Tensor t = torch::ones({1000});
    if (absl::Status s = (*group)->SumInPlace({t}, "the test's sum of step " + std::to_string(step)); !s.ok()) {
      std::fprintf(stderr, "%s\n", std::string(s.message()).c_str());
      return 2;
    }
    std::printf("step %d sum %g\n", step, t[0].item<double>());
    std::fflush(stdout);
    if (step == die_after) std::_Exit(9);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return 0;
}
