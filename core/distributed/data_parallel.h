// The process group of a data-parallel training (docs/design.md section 14): LibTorch's c10d with its Gloo
// backend over TCP, started from a TCPStore that rank 0 hosts at the rendezvous address. It offers what the
// trainers need and nothing else: the same initial weights on every rank (Broadcast), tensors summed across ranks
// in buckets that are all in flight at once (SumInPlace; the gradients go through GradientExchange below, which
// starts its buckets during backward), barriers, and agreement checks through the store.
//
// Failure is the point of this wrapper: every collective has the rendezvous timeout, and a collective that fails
// (a peer's connection closed, a timeout) asks the store which ranks are still there, so the error names the rank
// that vanished rather than a socket address. Every method is called by every rank in the same order.
//
// LibTorch and c10d stay in data_parallel.cc; this header is for the trainers' .cc files (which have LibTorch).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/distributed/rendezvous.h"
#include "core/distributed/sharded_work.h"
#include "core/nn/weight_average.h"

namespace meshae::distributed {

class DataParallelGroup {
 public:
  // Blocks until every rank has joined. Unavailable naming the ranks that did not arrive within the timeout (or
  // the rendezvous address when rank 0's store cannot be reached); InvalidArgument for options with one rank.
  static absl::StatusOr<std::shared_ptr<DataParallelGroup>> Join(const RendezvousOptions& options);
  ~DataParallelGroup();
  DataParallelGroup(const DataParallelGroup&) = delete;
  DataParallelGroup& operator=(const DataParallelGroup&) = delete;

  int rank() const { return options_.rank; }
  int world_size() const { return options_.world_size; }
  bool is_root() const { return options_.rank == 0; }
  const RendezvousOptions& options() const { return options_; }

  // Rank 0's values into every rank's tensors, in place (one flat buffer per dtype). `what` names the collective
  // in errors.
  absl::Status Broadcast(const std::vector<torch::Tensor>& tensors, const std::string& what);
  // Every rank's tensors summed, in place on every rank. Float32 tensors travel in buckets of at most
  // `bucket_bytes` (the tensors of a bucket flattened into one buffer), every bucket's all-reduce started before
  // the first is waited for, so that Gloo's threads pipeline them.
  absl::Status SumInPlace(const std::vector<torch::Tensor>& tensors, const std::string& what);
  absl::Status Barrier(const std::string& what);
  // FailedPrecondition naming the ranks whose `value` differs from rank 0's (settings every rank must share), on
  // every rank.
  absl::Status AgreeWithRoot(const std::string& key, const std::string& value, const std::string& what);
  // Rank 0's `bytes` on every rank (through the store; the other ranks' argument is ignored). When rank 0 passes
  // an error instead, every other rank gets FailedPrecondition quoting it.
  absl::StatusOr<std::string> ShareFromRoot(const std::string& key, const absl::StatusOr<std::string>& bytes,
                                            const std::string& what);
  // Every rank's `bytes`, in rank order, on every rank (through the store, for results too irregular for a
  // tensor collective: a shard's point maps, say). The store keeps them only until every rank has read them.
  absl::StatusOr<std::vector<std::string>> AllGather(const std::string& bytes, const std::string& what);
  // Records this rank's failure where the others can read it, so that their error names it and its cause.
  void RecordFailure(const absl::Status& status);
  // The failures other ranks recorded ("rank 2: <message>; ..."), empty when none.
  std::string RecordedFailures();

  int64_t bucket_bytes() const { return bucket_bytes_; }
  void set_bucket_bytes(int64_t bytes) { bucket_bytes_ = bytes; }
  // Wall time spent inside collectives so far (the communication share of a step, for benchmarks).
  double communication_seconds() const { return communication_seconds_; }

 private:
  struct Impl;
  DataParallelGroup(RendezvousOptions options, std::unique_ptr<Impl> impl);
  // The error of a failed collective: which ranks answer through the store, and which do not.
  absl::Status CollectiveFailed(const std::string& what, const std::string& cause);

  friend class GradientExchange;  // starts its buckets' all-reduces itself, during backward

  RendezvousOptions options_;
  std::unique_ptr<Impl> impl_;
  int64_t bucket_bytes_ = int64_t{25} << 20;  // DDP's default bucket size
  int64_t collectives_ = 0;                  // every rank counts the same collectives: a shared sequence number
  double communication_seconds_ = 0;
};

}  // namespace meshae::distributed

namespace meshae::distributed {

// The gradient exchange of a training's steps, the same for every trainer, with the all-reduce overlapping the
// step's last backward pass, as PyTorch's DDP does. Not c10d's Reducer (DDP's engine): it averages over the world
// size and needs every rank to run a backward every step, where here a rank may have no example in a short last
// step or may have failed, and the sum carries the step's loss and failure flag. The parameters are cut
// into buckets in reverse order, the order backward mostly produces their gradients; the first bucket is at most
// 1 MiB so that it leaves early, the others at most the group's bucket_bytes(). A hook on every parameter copies
// its gradient into its bucket's buffer during the armed backward, and a bucket whose parameters all have theirs
// starts its all-reduce at once, in bucket order (the same on every rank whatever order the gradients come in),
// while backward goes on. Finish starts what is left (parameters backward did not reach, every bucket of a rank
// that had no example or failed), waits, and writes the sums into the gradients.
//
// One exchange per training, built after the weights are final (resume, broadcast) and used by one thread. Without
// a group it does nothing and Finish returns `local`.
class GradientExchange {
 public:
  GradientExchange(DataParallelGroup* group, std::vector<torch::Tensor> parameters);
  ~GradientExchange();  // removes the hooks
  GradientExchange(const GradientExchange&) = delete;
  GradientExchange& operator=(const GradientExchange&) = delete;

  // Call right before this rank's last backward of a step: its gradients plus what the step's earlier backward
  // passes accumulated are what the buckets send. Earlier backward passes (a batch of several examples) only
  // accumulate, as without a group.
  void ArmLastBackward();
  // Every parameter's gradient summed across ranks (zeros where a rank has none, so that every rank sends the same
  // buffers), with `scalars` (a step's loss sum, say) and whether this rank's step failed (`local`) summed in the
  // last, small all-reduce. When any rank failed, every rank returns an error: its own, or Aborted naming the failed
  // ranks and their causes; a failed collective names the rank that vanished.
  absl::Status Finish(std::vector<double>& scalars, const absl::Status& local, const std::string& what);

  int64_t bucket_count() const;
  // Buckets whose all-reduce started inside a backward pass, over the exchange's life: the overlap.
  int64_t buckets_started_in_backward() const;

 private:
  struct State;
  DataParallelGroup* group_;
  std::unique_ptr<State> state_;
};

// One step's exchange without overlap (a GradientExchange that is never armed), for a caller with no backward to
// overlap; the contract of GradientExchange::Finish.
absl::Status SumGradients(DataParallelGroup* group, const std::vector<torch::Tensor>& parameters,
                          std::vector<double>& scalars, const absl::Status& local, const std::string& what);

// AllRanksOk, for a stage's verdict on every rank: core/distributed/sharded_work.h.

// A trainer's --resume, the same on every rank: rank 0 reads the checkpoint in `dir` (none there: every rank
// starts afresh) and sends its bytes to the others, which load them from a private temporary copy, so weights,
// Adam state and weight average agree without a shared directory. Returns the epoch it finished (0: none); an
// error on any rank stops every rank (AllRanksOk). Without a group: nn::LoadTrainingCheckpoint.
absl::StatusOr<int> LoadCheckpointOnEveryRank(DataParallelGroup* group, const std::string& dir,
                                              torch::nn::Module& network, torch::optim::Optimizer& optimizer,
                                              nn::WeightAverage* average);

// A trainer's agreement check before its first step: every rank must train with rank 0's `settings` (the options
// that shape the trajectory, as text), a network of the same parameter names and shapes, and the same `items` (the
// examples' or shapes' names, in order). FailedPrecondition on every rank naming the ranks that differ; a no-op
// without a group.
absl::Status AgreeOnTraining(DataParallelGroup* group, const std::string& key, const std::string& settings,
                             torch::nn::Module& network, const std::vector<std::string>& items,
                             const std::string& what);

// Rank 0's parameters and buffers into every rank's `module` (the same initial weights everywhere); a no-op
// without a group.
absl::Status BroadcastModule(DataParallelGroup* group, torch::nn::Module& module, const std::string& what);

}  // namespace meshae::distributed
