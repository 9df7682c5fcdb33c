#include "core/distributed/data_parallel.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <unistd.h>

#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/common/file_util.h"
#include "core/common/status_macros.h"
#include "core/common/timer.h"
#include "core/nn/training_checkpoint.h"

namespace meshae::distributed {
namespace {

using Clock = std::chrono::steady_clock;
constexpr std::chrono::milliseconds kHeartbeatInterval{500};
// A rank whose heartbeat does not move over this window after a failure is taken for gone.
constexpr std::chrono::milliseconds kLivenessWindow{2500};

std::string HeartbeatKey(int rank) { return absl::StrCat("meshae/heartbeat/", rank); }
std::string JoinedKey(int rank) { return absl::StrCat("meshae/joined/", rank); }

std::chrono::milliseconds Millis(double seconds) {
  return std::chrono::milliseconds(static_cast<int64_t>(std::ceil(seconds * 1000)));
}

std::string RankList(const std::vector<int>& ranks) {
  return absl::StrCat(ranks.size() == 1 ? "rank " : "ranks ", absl::StrJoin(ranks, ", "));
}

c10::intrusive_ptr<c10d::TCPStore> ConnectStore(const RendezvousOptions& o, bool server) {
  c10d::TCPStoreOptions store;
  store.port = static_cast<uint16_t>(o.master_port);
  store.isServer = server;
  store.numWorkers = server ? c10::optional<size_t>(o.world_size) : c10::nullopt;
  store.waitWorkers = false;  // the joined keys below say who came, which the store's own wait does not
  store.timeout = Millis(o.timeout_seconds);
  return c10::make_intrusive<c10d::TCPStore>(o.master_host, store);
}

// Bumps this rank's heartbeat counter in the store until stopped, over its own store connection (store clients
// are not shared between threads), so that a rank blocked in a collective still shows that it is alive.
class Heartbeat {
 public:
  Heartbeat(const RendezvousOptions& o) : thread_([this, o] { Run(o); }) {}
  ~Heartbeat() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    thread_.join();  // at most one store call (bounded by the timeout) away
  }

 private:
  void Run(const RendezvousOptions& o) {
    c10::intrusive_ptr<c10d::TCPStore> store;
    try {
      store = ConnectStore(o, /*server=*/false);
    } catch (const std::exception&) {
      return;  // the collectives will fail and say why
    }
    for (;;) {
      try {
        store->add(HeartbeatKey(o.rank), 1);  // not under the mutex: a stalled store must not stall the destructor
      } catch (const std::exception&) {
        return;  // the store (rank 0) is gone
      }
      std::unique_lock<std::mutex> lock(mutex_);
      if (wake_.wait_for(lock, kHeartbeatInterval, [this] { return stop_; })) return;
    }
  }

  std::mutex mutex_;
  std::condition_variable wake_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace

struct DataParallelGroup::Impl {
  c10::intrusive_ptr<c10d::TCPStore> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group;
  std::unique_ptr<Heartbeat> heartbeat;
};

DataParallelGroup::DataParallelGroup(RendezvousOptions options, std::unique_ptr<Impl> impl)
    : options_(std::move(options)), impl_(std::move(impl)) {}

DataParallelGroup::~DataParallelGroup() {
  if (impl_ == nullptr) return;
  impl_->heartbeat.reset();
  impl_->group.reset();
}

absl::StatusOr<std::shared_ptr<DataParallelGroup>> DataParallelGroup::Join(const RendezvousOptions& o) {
  if (!o.distributed()) return absl::InvalidArgumentError("a data-parallel group needs a world size above 1");
  const std::string address = absl::StrCat(o.master_host, ":", o.master_port);
  auto impl = std::make_unique<Impl>();
  try {
    impl->store = ConnectStore(o, /*server=*/o.rank == 0);
    impl->store->set(JoinedKey(o.rank), std::vector<uint8_t>{1});
  } catch (const std::exception& e) {
    return absl::UnavailableError(absl::StrCat("rank ", o.rank, " of ", o.world_size, ": cannot ",
                                               o.rank == 0 ? "host" : "reach", " the rendezvous store at ", address,
                                               " within ", o.timeout_seconds, " s: ", e.what()));
  }
  // Wait for every rank's joined key, so that a missing rank is named rather than timed out anonymously.
  const Clock::time_point deadline = Clock::now() + Millis(o.timeout_seconds);
  std::vector<int> missing;
  for (;;) {
    missing.clear();
    try {
      for (int r = 0; r < o.world_size; ++r) {
        if (!impl->store->check({JoinedKey(r)})) missing.push_back(r);
      }
    } catch (const std::exception& e) {
      return absl::UnavailableError(absl::StrCat("rank ", o.rank, ": lost the rendezvous store at ", address,
                                                 " while waiting for the other ranks: ", e.what()));
    }
    if (missing.empty() || Clock::now() > deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (!missing.empty()) {
    return absl::UnavailableError(absl::StrCat("rendezvous at ", address, ": ", RankList(missing), " of ",
                                               o.world_size, " did not join within ", o.timeout_seconds, " s"));
  }
  try {
    auto gloo = c10d::ProcessGroupGloo::Options::create(Millis(o.timeout_seconds));
    // The interface as PyTorch's launchers name it (GLOO_SOCKET_IFNAME); else the address the hostname resolves to.
    const char* interface = std::getenv("GLOO_SOCKET_IFNAME");
    gloo->devices.push_back(interface != nullptr && *interface != '\0'
                                ? c10d::ProcessGroupGloo::createDeviceForInterface(interface)
                                : c10d::ProcessGroupGloo::createDefaultDevice());
    impl->group = c10::make_intrusive<c10d::ProcessGroupGloo>(impl->store, o.rank, o.world_size, gloo);
  } catch (const std::exception& e) {
    return absl::UnavailableError(
        absl::StrCat("rank ", o.rank, ": cannot connect the Gloo process group (rendezvous ", address, "): ", e.what()));
  }
  impl->heartbeat = std::make_unique<Heartbeat>(o);
  return std::shared_ptr<DataParallelGroup>(new DataParallelGroup(o, std::move(impl)));
}

absl::Status DataParallelGroup::CollectiveFailed(const std::string& what, const std::string& cause) {
  const std::string address = absl::StrCat(options_.master_host, ":", options_.master_port);
  const std::string where = absl::StrCat("data-parallel training, rank ", rank(), " of ", world_size(), ", ", what,
                                         " (collective ", collectives_, ")");
  std::vector<int> gone;
  try {
    impl_->store->setTimeout(std::chrono::seconds(5));  // the probe must not add another full timeout
    std::vector<int64_t> before(world_size());
    for (int r = 0; r < world_size(); ++r) before[r] = impl_->store->add(HeartbeatKey(r), 0);
    std::this_thread::sleep_for(kLivenessWindow);
    for (int r = 0; r < world_size(); ++r) {
      if (r != rank() && impl_->store->add(HeartbeatKey(r), 0) == before[r]) gone.push_back(r);
    }
  } catch (const std::exception&) {
    if (!is_root()) {
      return absl::UnavailableError(absl::StrCat(where, ": rank 0 vanished (its rendezvous store at ", address,
                                                 " no longer answers): ", cause));
    }
  }
  const std::string recorded = RecordedFailures();
  if (!recorded.empty()) return absl::AbortedError(absl::StrCat(where, ": ", recorded));
  if (gone.empty()) {
    return absl::UnavailableError(absl::StrCat(where, " failed although every rank still answers (a rank slower "
                                               "than the timeout of ", options_.timeout_seconds, " s, or ranks "
                                               "started with different networks?): ", cause));
  }
  return absl::UnavailableError(absl::StrCat(where, ": ", RankList(gone), " vanished (no heartbeat for ",
                                             kLivenessWindow.count(), " ms): ", cause));
}

absl::Status DataParallelGroup::Broadcast(const std::vector<torch::Tensor>& tensors, const std::string& what) {
  Stopwatch watch;
  ++collectives_;
  // One flat buffer per dtype keeps the collective count independent of the parameter count.
  std::vector<torch::Tensor> floats, others;
  for (const torch::Tensor& t : tensors) (t.scalar_type() == torch::kFloat32 ? floats : others).push_back(t);
  try {
    torch::NoGradGuard no_grad;
    if (!floats.empty()) {
      std::vector<torch::Tensor> flat{torch::cat([&] {
        std::vector<torch::Tensor> views;
        for (const torch::Tensor& t : floats) views.push_back(t.reshape({-1}));
        return views;
      }())};
      impl_->group->broadcast(flat, c10d::BroadcastOptions{0})->wait();
      int64_t offset = 0;
      for (const torch::Tensor& t : floats) {
        t.copy_(flat[0].narrow(0, offset, t.numel()).view_as(t));
        offset += t.numel();
      }
    }
    for (const torch::Tensor& t : others) {
      std::vector<torch::Tensor> one{t.contiguous()};
      impl_->group->broadcast(one, c10d::BroadcastOptions{0})->wait();
      if (!one[0].is_same(t)) t.copy_(one[0]);
    }
  } catch (const std::exception& e) {
    communication_seconds_ += watch.Seconds();
    return CollectiveFailed(what, e.what());
  }
  communication_seconds_ += watch.Seconds();
  return absl::OkStatus();
}

absl::Status DataParallelGroup::SumInPlace(const std::vector<torch::Tensor>& tensors, const std::string& what) {
  Stopwatch watch;
  ++collectives_;
  struct Bucket {
    std::vector<torch::Tensor> members;
    std::vector<torch::Tensor> flat;
    c10::intrusive_ptr<c10d::Work> work;
  };
  std::vector<Bucket> buckets;
  try {
    torch::NoGradGuard no_grad;
    int64_t bytes = 0;
    for (const torch::Tensor& t : tensors) {
      if (t.scalar_type() != torch::kFloat32) {
        return absl::InvalidArgumentError(absl::StrCat(what, ": only float32 tensors are summed"));
      }
      const int64_t size = t.numel() * static_cast<int64_t>(sizeof(float));
      if (buckets.empty() || (bytes + size > bucket_bytes_ && !buckets.back().members.empty())) {
        buckets.emplace_back();
        bytes = 0;
      }
      buckets.back().members.push_back(t);
      bytes += size;
    }
    for (Bucket& b : buckets) {
      std::vector<torch::Tensor> views;
      for (const torch::Tensor& t : b.members) views.push_back(t.reshape({-1}));
      b.flat = {torch::cat(views)};
      b.work = impl_->group->allreduce(b.flat, c10d::AllreduceOptions{c10d::ReduceOp::SUM});
    }
    for (Bucket& b : buckets) {
      b.work->wait();
      int64_t offset = 0;
      for (const torch::Tensor& t : b.members) {
        t.copy_(b.flat[0].narrow(0, offset, t.numel()).view_as(t));
        offset += t.numel();
      }
    }
  } catch (const std::exception& e) {
    communication_seconds_ += watch.Seconds();
    return CollectiveFailed(what, e.what());
  }
  communication_seconds_ += watch.Seconds();
  return absl::OkStatus();
}

absl::Status DataParallelGroup::Barrier(const std::string& what) {
  Stopwatch watch;
  ++collectives_;
  try {
    impl_->group->barrier()->wait();
  } catch (const std::exception& e) {
    communication_seconds_ += watch.Seconds();
    return CollectiveFailed(what, e.what());
  }
  communication_seconds_ += watch.Seconds();
  return absl::OkStatus();
}

absl::Status DataParallelGroup::AgreeWithRoot(const std::string& key, const std::string& value,
                                              const std::string& what) {
  const std::string store_key = absl::StrCat("meshae/agree/", key);
  std::string root_value;
  try {
    if (is_root()) impl_->store->set(store_key, std::vector<uint8_t>(value.begin(), value.end()));
    const std::vector<uint8_t> bytes = impl_->store->get(store_key);  // waits for rank 0's set, up to the timeout
    root_value.assign(bytes.begin(), bytes.end());
  } catch (const std::exception& e) {
    return CollectiveFailed(absl::StrCat("agreeing on ", what), e.what());
  }
  // Every rank learns who disagrees (a flag per rank, summed), so that all of them stop with the same reason
  // rather than the agreeing ones timing out on the ones that left.
  torch::Tensor disagree = torch::zeros({world_size()}, torch::kFloat32);
  if (root_value != value) disagree[rank()] = 1.0f;
  MESHAE_RETURN_IF_ERROR(SumInPlace({disagree}, absl::StrCat("agreeing on ", what)));
  std::vector<int> differing;
  for (int r = 0; r < world_size(); ++r) {
    if (disagree[r].item<float>() > 0) differing.push_back(r);
  }
  if (!differing.empty()) {
    return absl::FailedPreconditionError(absl::StrCat(
        "data-parallel training: ", RankList(differing), " disagree", differing.size() == 1 ? "s" : "",
        " with rank 0 on the ", what, " (every rank must be started with the same settings and data)"));
  }
  return absl::OkStatus();
}

void DataParallelGroup::RecordFailure(const absl::Status& status) {
  try {
    const std::string text = status.ToString().substr(0, 2000);
    impl_->store->set(absl::StrCat("meshae/error/", rank()), std::vector<uint8_t>(text.begin(), text.end()));
  } catch (const std::exception&) {
    // the store is gone: the others will say so
  }
}

std::string DataParallelGroup::RecordedFailures() {
  std::string out;
  try {
    for (int r = 0; r < world_size(); ++r) {
      const std::string key = absl::StrCat("meshae/error/", r);
      if (r == rank() || !impl_->store->check({key})) continue;
      const std::vector<uint8_t> bytes = impl_->store->get(key);
      absl::StrAppend(&out, out.empty() ? "" : "; ", "rank ", r, " failed: ", std::string(bytes.begin(), bytes.end()));
    }
  } catch (const std::exception&) {
  }
  return out;
}

absl::StatusOr<std::string> DataParallelGroup::ShareFromRoot(const std::string& key,
                                                             const absl::StatusOr<std::string>& bytes,
                                                             const std::string& what) {
  // Keyed by the collective's sequence number too, so that sharing the same key twice never reads an old value.
  const std::string store_key = absl::StrCat("meshae/share/", ++collectives_, "/", key);
  std::vector<uint8_t> value;
  try {
    if (is_root()) {
      // One marker byte: 'v' value follows, 'e' an error message follows.
      const std::string payload = bytes.ok() ? "v" + *bytes : "e" + bytes.status().ToString();
      impl_->store->set(store_key, std::vector<uint8_t>(payload.begin(), payload.end()));
    }
    value = impl_->store->get(store_key);  // waits for rank 0's set, up to the timeout
  } catch (const std::exception& e) {
    return CollectiveFailed(absl::StrCat("sharing ", what), e.what());
  }
  MESHAE_RETURN_IF_ERROR(Barrier(absl::StrCat("sharing ", what)));  // every rank has it: rank 0 may go on
  if (is_root()) {
    try {
      impl_->store->deleteKey(store_key);  // a checkpoint need not stay in the store's memory for the whole run
    } catch (const std::exception&) {
      // Only memory is lost.
    }
  }
  if (value.empty()) return absl::InternalError(absl::StrCat("sharing ", what, ": empty value"));
  std::string payload(value.begin() + 1, value.end());
  if (value.front() == 'e') {
    if (is_root()) return bytes.status();
    return absl::FailedPreconditionError(absl::StrCat("rank 0 could not provide the ", what, ": ", payload));
  }
  return payload;
}

absl::StatusOr<std::vector<std::string>> DataParallelGroup::AllGather(const std::string& bytes,
                                                                    const std::string& what) {
  // Keyed by the collective's sequence number, which every rank counts alike, so no two gathers share keys.
  const std::string prefix = absl::StrCat("meshae/gather/", ++collectives_, "/");
  Stopwatch watch;
  std::vector<std::string> gathered(world_size());
  try {
    impl_->store->set(absl::StrCat(prefix, rank()), std::vector<uint8_t>(bytes.begin(), bytes.end()));
    for (int r = 0; r < world_size(); ++r) {
      if (r == rank()) {
        gathered[r] = bytes;  // its own need not come back through the store
        continue;
      }
      const std::vector<uint8_t> value = impl_->store->get(absl::StrCat(prefix, r));  // waits, up to the timeout
      gathered[r].assign(value.begin(), value.end());
    }
  } catch (const std::exception& e) {
    communication_seconds_ += watch.Seconds();
    return CollectiveFailed(absl::StrCat("gathering ", what), e.what());
  }
  communication_seconds_ += watch.Seconds();
  MESHAE_RETURN_IF_ERROR(Barrier(absl::StrCat("gathering ", what)));  // every rank has read every value
  try {
    impl_->store->deleteKey(absl::StrCat(prefix, rank()));  // rank 0's store holds no copy for the rest of the run
  } catch (const std::exception&) {
    // Only memory in the store is lost; the next collective reports a store that is gone.
  }
  return gathered;
}

}  // namespace meshae::distributed

namespace meshae::distributed {

namespace {

constexpr int64_t kFirstBucketBytes = int64_t{1} << 20;  // DDP's first_bucket_bytes_cap: the first sum leaves early

// Every rank's verdict once `failed` (how many ranks failed, summed across them) is known: OK when none did, this
// rank's own error when it failed, otherwise Aborted naming the ranks that failed and why.
absl::Status GroupVerdict(DataParallelGroup& group, double failed, const absl::Status& mine, const std::string& what) {
  if (failed <= 0) return absl::OkStatus();
  if (!mine.ok()) return mine;
  return absl::AbortedError(absl::StrCat("data-parallel training, ", what, ": ", group.RecordedFailures()));
}

}  // namespace

struct GradientExchange::State {
  struct Bucket {
    std::vector<int> members;      // parameter indices
    std::vector<int64_t> offsets;  // each member's start in `flat`
    torch::Tensor flat;            // the bucket's buffer, reused every step
    int pending = 0;               // members whose gradient has not arrived in this step's armed backward
    c10::intrusive_ptr<c10d::Work> work;
  };

  std::vector<torch::Tensor> parameters;
  std::vector<int> bucket_of, position_in_bucket;
  std::vector<bool> arrived;
  std::vector<Bucket> buckets;
  std::vector<unsigned> hooks;
  c10d::ProcessGroupGloo* group = nullptr;

  std::mutex mutex;  // the hooks and Finish (CPU backward runs hooks on the calling thread; this is for safety)
  bool armed = false;
  size_t next_to_start = 0;  // buckets start in order, the same on every rank
  std::string start_error;   // an all-reduce that could not start: Finish reports the collective failed
  std::string hook_error;    // a gradient that came after its bucket had left: this rank's step failed
  std::string config_error;  // parameters the exchange cannot sum (the same on every rank)
  int64_t started_in_backward = 0;

  void ResetForNextStep() {
    for (Bucket& b : buckets) {
      b.work.reset();
      b.pending = static_cast<int>(b.members.size());
    }
    std::fill(arrived.begin(), arrived.end(), false);
    next_to_start = 0;
    hook_error.clear();
  }

  torch::Tensor Slice(const Bucket& b, int member) const {
    return b.flat.narrow(0, b.offsets[member], parameters[b.members[member]].numel());
  }

  void Start(Bucket& b) {
    if (!start_error.empty()) return;  // the group is broken: Finish says so, and starts nothing more
    try {
      std::vector<torch::Tensor> flat{b.flat};
      b.work = group->allreduce(flat, c10d::AllreduceOptions{c10d::ReduceOp::SUM});
    } catch (const std::exception& e) {
      start_error = e.what();
    }
  }

  void StartReadyBuckets(bool in_backward) {
    while (next_to_start < buckets.size() && buckets[next_to_start].pending == 0) {
      Start(buckets[next_to_start]);
      ++next_to_start;
      if (in_backward) ++started_in_backward;
    }
  }

  // A parameter's gradient from the armed backward, before autograd adds it to the parameter's .grad: the bucket
  // gets .grad + gradient, which is what .grad holds after backward, bit for bit (the sum is the same addition).
  void OnGradient(int index, const torch::Tensor& gradient) {
    std::lock_guard<std::mutex> lock(mutex);
    if (!armed) return;
    Bucket& b = buckets[bucket_of[index]];
    if (arrived[index] || static_cast<size_t>(bucket_of[index]) < next_to_start) {
      hook_error = absl::StrCat("the gradient of parameter ", index, " came twice in one backward pass");
      return;
    }
    torch::NoGradGuard no_grad;
    torch::Tensor slice = Slice(b, position_in_bucket[index]);
    slice.copy_(gradient.reshape({-1}));
    const torch::Tensor& accumulated = parameters[index].grad();
    if (accumulated.defined()) slice.add_(accumulated.reshape({-1}));
    arrived[index] = true;
    --b.pending;
    StartReadyBuckets(/*in_backward=*/true);
  }
};

GradientExchange::GradientExchange(DataParallelGroup* group, std::vector<torch::Tensor> parameters)
    : group_(group), state_(std::make_unique<State>()) {
  if (group_ == nullptr) return;
  State& st = *state_;
  st.group = group_->impl_->group.get();
  st.parameters = std::move(parameters);
  const int n = static_cast<int>(st.parameters.size());
  st.bucket_of.assign(n, 0);
  st.position_in_bucket.assign(n, 0);
  st.arrived.assign(n, false);
  int64_t bytes = 0, offset = 0;
  for (int i = n - 1; i >= 0; --i) {  // reverse order: the last layers' gradients come first
    const torch::Tensor& p = st.parameters[i];
    const int64_t size = p.numel() * static_cast<int64_t>(sizeof(float));
    const int64_t cap = st.buckets.size() <= 1 ? std::min(kFirstBucketBytes, group_->bucket_bytes())
                                               : group_->bucket_bytes();
    if (st.buckets.empty() || (bytes + size > cap && !st.buckets.back().members.empty())) {
      if (!st.buckets.empty()) st.buckets.back().flat = torch::empty({offset}, torch::kFloat32);
      st.buckets.emplace_back();
      bytes = offset = 0;
    }
    State::Bucket& b = st.buckets.back();
    st.bucket_of[i] = static_cast<int>(st.buckets.size() - 1);
    st.position_in_bucket[i] = static_cast<int>(b.members.size());
    b.members.push_back(i);
    b.offsets.push_back(offset);
    bytes += size;
    offset += p.numel();
  }
  if (!st.buckets.empty()) st.buckets.back().flat = torch::empty({offset}, torch::kFloat32);
  st.ResetForNextStep();
  for (const torch::Tensor& p : st.parameters) {
    if (p.scalar_type() != torch::kFloat32) st.config_error = "only float32 parameters are summed";
  }
  for (int i = 0; i < n; ++i) {
    if (!st.parameters[i].requires_grad()) continue;  // never reached by backward: Finish sends its .grad or zeros
    State* state = state_.get();
    st.hooks.push_back(st.parameters[i].register_hook([state, i](torch::Tensor gradient) {
      state->OnGradient(i, gradient);
    }));
  }
}

GradientExchange::~GradientExchange() {
  if (group_ == nullptr) return;
  size_t k = 0;
  for (const torch::Tensor& p : state_->parameters) {
    if (p.requires_grad() && k < state_->hooks.size()) p.remove_hook(state_->hooks[k++]);
  }
}

void GradientExchange::ArmLastBackward() {
  if (group_ == nullptr) return;
  std::lock_guard<std::mutex> lock(state_->mutex);
  state_->armed = true;
}

int64_t GradientExchange::bucket_count() const { return static_cast<int64_t>(state_->buckets.size()); }

int64_t GradientExchange::buckets_started_in_backward() const { return state_->started_in_backward; }

absl::Status GradientExchange::Finish(std::vector<double>& scalars, const absl::Status& local,
                                      const std::string& what) {
  if (group_ == nullptr) return local;
  State& st = *state_;
  if (!st.config_error.empty()) return absl::InvalidArgumentError(absl::StrCat(what, ": ", st.config_error));
  Stopwatch watch;
  std::lock_guard<std::mutex> lock(st.mutex);
  st.armed = false;
  absl::Status mine = local;
  if (mine.ok() && !st.hook_error.empty()) mine = absl::InternalError(st.hook_error);
  if (!mine.ok()) group_->RecordFailure(mine);
  ++group_->collectives_;
  try {
    torch::NoGradGuard no_grad;
    // What backward did not reach: this step's accumulated gradient, or zeros.
    for (size_t k = st.next_to_start; k < st.buckets.size(); ++k) {
      State::Bucket& b = st.buckets[k];
      for (size_t m = 0; m < b.members.size(); ++m) {
        if (st.arrived[b.members[m]]) continue;
        const torch::Tensor& grad = st.parameters[b.members[m]].grad();
        torch::Tensor slice = st.Slice(b, static_cast<int>(m));
        if (grad.defined()) {
          slice.copy_(grad.reshape({-1}));
        } else {
          slice.zero_();
        }
      }
      b.pending = 0;
    }
    st.StartReadyBuckets(/*in_backward=*/false);
    scalars.push_back(mine.ok() ? 0.0 : 1.0);  // how many ranks failed this step
    torch::Tensor packed = torch::empty({static_cast<int64_t>(scalars.size())}, torch::kFloat32);
    for (size_t i = 0; i < scalars.size(); ++i) packed[static_cast<int64_t>(i)] = scalars[i];
    std::vector<torch::Tensor> small{packed};
    c10::intrusive_ptr<c10d::Work> scalar_work;
    if (st.start_error.empty()) {
      scalar_work = st.group->allreduce(small, c10d::AllreduceOptions{c10d::ReduceOp::SUM});
    }
    for (State::Bucket& b : st.buckets) {
      if (b.work) b.work->wait();
    }
    if (scalar_work) scalar_work->wait();
    if (!st.start_error.empty()) throw std::runtime_error(st.start_error);
    for (State::Bucket& b : st.buckets) {
      for (size_t m = 0; m < b.members.size(); ++m) {
        torch::Tensor& grad = st.parameters[b.members[m]].mutable_grad();
        const torch::Tensor sum = st.Slice(b, static_cast<int>(m)).view_as(st.parameters[b.members[m]]);
        if (grad.defined()) {
          grad.copy_(sum);
        } else {
          grad = sum.clone();
        }
      }
    }
    for (size_t i = 0; i < scalars.size(); ++i) scalars[i] = packed[static_cast<int64_t>(i)].item<double>();
  } catch (const std::exception& e) {
    group_->communication_seconds_ += watch.Seconds();
    st.ResetForNextStep();
    return group_->CollectiveFailed(what, e.what());
  }
  group_->communication_seconds_ += watch.Seconds();
  st.ResetForNextStep();
  const double failed = scalars.back();
  scalars.pop_back();
  return GroupVerdict(*group_, failed, mine, what);
}

absl::Status SumGradients(DataParallelGroup* group, const std::vector<torch::Tensor>& parameters,
                          std::vector<double>& scalars, const absl::Status& local, const std::string& what) {
  GradientExchange exchange(group, parameters);
  return exchange.Finish(scalars, local, what);
}

absl::Status AllRanksOk(DataParallelGroup* group, const absl::Status& local, const std::string& what) {
  if (group == nullptr) return local;
  if (!local.ok()) group->RecordFailure(local);
  torch::Tensor failed = torch::full({1}, local.ok() ? 0.0f : 1.0f);
  MESHAE_RETURN_IF_ERROR(group->SumInPlace({failed}, what));
  return GroupVerdict(*group, failed[0].item<float>(), local, what);
}

namespace {

// Rank 0's checkpoint file, read on rank 0 for ShareFromRoot: 'c' then its bytes; an empty string when there is none.
absl::StatusOr<std::string> RootCheckpointBytes(const std::string& dir, const std::string& file) {
  const std::string path = (std::filesystem::path(dir) / file).string();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return std::string();
  MESHAE_ASSIGN_OR_RETURN(std::string content, ReadFileToString(path));
  return "c" + content;
}

// A non-root rank's private copy of the shared checkpoint: the directory it loads from.
absl::StatusOr<std::string> WritePrivateCheckpoint(int rank, const std::string& shared, const std::string& file) {
  std::error_code ec;
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path(ec) / absl::StrCat("meshae-rank", rank, "-", ::getpid(), "-checkpoint");
  std::filesystem::remove_all(dir, ec);
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", dir.string(), ": ", ec.message()));
  if (!shared.empty()) {
    MESHAE_RETURN_IF_ERROR(WriteFileAtomically((dir / file).string(), std::string_view(shared).substr(1)));
  }
  return dir.string();
}

}  // namespace

absl::StatusOr<int> LoadCheckpointOnEveryRank(DataParallelGroup* group, const std::string& dir,
                                              torch::nn::Module& network, torch::optim::Optimizer& optimizer,
                                              nn::WeightAverage* average) {
  if (group == nullptr) return nn::LoadTrainingCheckpoint(dir, network, optimizer, average);
  const std::string file = nn::kCheckpointFileName;
  const absl::StatusOr<std::string> bytes = group->is_root() ? RootCheckpointBytes(dir, file) : std::string();
  // Every rank gets rank 0's bytes or its error (a failed share fails on every rank alike).
  MESHAE_ASSIGN_OR_RETURN(const std::string shared, group->ShareFromRoot("checkpoint:" + dir, bytes, "checkpoint"));
  // From here on failures are local (a rank's temporary directory, its load): every rank's verdict decides.
  const absl::StatusOr<std::string> load_dir =
      group->is_root() ? absl::StatusOr<std::string>(dir) : WritePrivateCheckpoint(group->rank(), shared, file);
  absl::StatusOr<int> done =
      load_dir.ok() ? nn::LoadTrainingCheckpoint(*load_dir, network, optimizer, average) : load_dir.status();
  if (load_dir.ok() && *load_dir != dir) {
    std::error_code ec;
    std::filesystem::remove_all(*load_dir, ec);
  }
  MESHAE_RETURN_IF_ERROR(AllRanksOk(group, done.status(), "loading the checkpoint"));
  return done;
}

absl::Status AgreeOnTraining(DataParallelGroup* group, const std::string& key, const std::string& settings,
                             torch::nn::Module& network, const std::vector<std::string>& items,
                             const std::string& what) {
  if (group == nullptr) return absl::OkStatus();
  std::string fingerprint = absl::StrCat(settings, "; network");
  for (const auto& p : network.named_parameters()) {
    absl::StrAppend(&fingerprint, " ", p.key(), "[", absl::StrJoin(p.value().sizes(), "x"), "]");
  }
  absl::StrAppend(&fingerprint, "; items ", absl::StrJoin(items, " "));
  return group->AgreeWithRoot(key, fingerprint, what);
}

absl::Status BroadcastModule(DataParallelGroup* group, torch::nn::Module& module, const std::string& what) {
  if (group == nullptr) return absl::OkStatus();
  std::vector<torch::Tensor> tensors;
  for (const torch::Tensor& p : module.parameters()) tensors.push_back(p);
  for (const torch::Tensor& b : module.buffers()) tensors.push_back(b);
  return group->Broadcast(tensors, what);
}

}  // namespace meshae::distributed
