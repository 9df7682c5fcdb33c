// The c10d/Gloo group on loopback: sums and broadcasts agree across ranks (also over several buckets), settings
// that differ from rank 0's are refused, a rank that never joins is named, and a rank that dies mid-training makes
// the other exit non-zero within the timeout with a message naming it (real processes, tests/core/distributed/
// rank_process.cc).
#include "core/distributed/data_parallel.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/strings/match.h"
#include "core/common/timer.h"
#include "tests/testing/free_port.h"
#include "tests/testing/rank_threads.h"
#include "tests/testing/run_command.h"

namespace meshae::distributed {
namespace {

using ::testing::HasSubstr;

int FreePort() { return testing::FreeLoopbackPort(); }

RendezvousOptions Loopback(int rank, int world, int port, double timeout = 20) {
  return testing::LoopbackRendezvous(rank, world, port, timeout);
}

// Runs `body(group)` on `world` ranks, one thread each, and returns each rank's status.
std::vector<absl::Status> OnRanks(int world, const std::function<absl::Status(DataParallelGroup&)>& body) {
  return testing::RunOnRanks(world, [&](const std::shared_ptr<DataParallelGroup>& group) { return body(*group); });
}

TEST(DataParallelTest, SumsAndBroadcastsAgreeAcrossRanksOverSeveralBuckets) {
  std::vector<std::vector<float>> sums(2), broadcast(2);
  const std::vector<absl::Status> results = OnRanks(2, [&](DataParallelGroup& g) -> absl::Status {
    g.set_bucket_bytes(64);  // 16 floats: the three tensors below travel in three buckets
    torch::Tensor a = torch::full({10}, static_cast<float>(g.rank() + 1));
    torch::Tensor b = torch::arange(12, torch::kFloat32).reshape({3, 4}) * (g.rank() + 1);
    torch::Tensor c = torch::full({20}, g.rank() == 0 ? 0.5f : 0.25f);
    if (absl::Status s = g.SumInPlace({a, b, c}, "sum"); !s.ok()) return s;
    sums[g.rank()] = {a[0].item<float>(), b[2][3].item<float>(), c[19].item<float>()};
    torch::Tensor w = torch::full({5}, static_cast<float>(10 * (g.rank() + 1)));
    torch::Tensor i = torch::full({2}, g.rank() + 7, torch::kInt64);
    if (absl::Status s = g.Broadcast({w, i}, "broadcast"); !s.ok()) return s;
    broadcast[g.rank()] = {w[4].item<float>(), static_cast<float>(i[1].item<int64_t>())};
    return g.Barrier("end");
  });
  for (const absl::Status& s : results) ASSERT_TRUE(s.ok()) << s;
  for (int r = 0; r < 2; ++r) {
    EXPECT_FLOAT_EQ(sums[r][0], 3.0f);
    EXPECT_FLOAT_EQ(sums[r][1], 11.0f * 3);
    EXPECT_FLOAT_EQ(sums[r][2], 0.75f);
    EXPECT_FLOAT_EQ(broadcast[r][0], 10.0f);
    EXPECT_FLOAT_EQ(broadcast[r][1], 7.0f);
  }
}

TEST(DataParallelTest, SumGradientsFillsMissingGradientsAndCarriesScalars) {
  std::vector<double> loss_sums(2);
  std::vector<float> grads(2);
  const std::vector<absl::Status> results = OnRanks(2, [&](DataParallelGroup& g) -> absl::Status {
    torch::Tensor p = torch::zeros({3}, torch::requires_grad());
    if (g.rank() == 0) (p.sum() * 2).backward();  // rank 1 had no example this step: no gradient at all
    std::vector<double> scalars{g.rank() == 0 ? 1.5 : 0.0};
    if (absl::Status s = SumGradients(&g, {p}, scalars, absl::OkStatus(), "gradients"); !s.ok()) return s;
    loss_sums[g.rank()] = scalars[0];
    grads[g.rank()] = p.grad()[1].item<float>();
    return absl::OkStatus();
  });
  for (const absl::Status& s : results) ASSERT_TRUE(s.ok()) << s;
  EXPECT_DOUBLE_EQ(loss_sums[0], 1.5);
  EXPECT_DOUBLE_EQ(loss_sums[1], 1.5);
  EXPECT_FLOAT_EQ(grads[0], 2.0f);
  EXPECT_FLOAT_EQ(grads[1], 2.0f);
}

// A small network trained 20 Adam steps on each rank's own data: the broadcast gives every rank rank 0's initial
// weights, the summed gradients keep them identical bit for bit.
TEST(DataParallelTest, RanksThatSumGradientsKeepIdenticalWeights) {
  std::vector<std::vector<torch::Tensor>> weights(2);
  const std::vector<absl::Status> results = OnRanks(2, [&](DataParallelGroup& g) -> absl::Status {
    torch::manual_seed(0);  // every thread draws from the global generator: only the broadcast makes them equal
    torch::nn::Sequential net(torch::nn::Linear(4, 16), torch::nn::Tanh(), torch::nn::Linear(16, 1));
    for (torch::Tensor p : net->parameters()) {
      torch::NoGradGuard no_grad;
      p.add_(static_cast<double>(g.rank()));  // rank 1 starts elsewhere
    }
    if (absl::Status s = BroadcastModule(&g, *net, "initial weights"); !s.ok()) return s;
    torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(1e-2));
    const torch::Tensor x = torch::linspace(-1, 1, 32).reshape({8, 4}) * (g.rank() + 1);
    for (int step = 0; step < 20; ++step) {
      adam.zero_grad();
      net->forward(x).pow(2).mean().backward();
      std::vector<double> scalars;
      if (absl::Status s = SumGradients(&g, net->parameters(), scalars, absl::OkStatus(), "step"); !s.ok()) return s;
      adam.step();
    }
    for (const torch::Tensor& p : net->parameters()) weights[g.rank()].push_back(p.detach().clone());
    return absl::OkStatus();
  });
  for (const absl::Status& s : results) ASSERT_TRUE(s.ok()) << s;
  ASSERT_EQ(weights[0].size(), weights[1].size());
  for (size_t i = 0; i < weights[0].size(); ++i) EXPECT_TRUE(torch::equal(weights[0][i], weights[1][i])) << i;
}

// Two examples per rank per step, the second's backward armed: the buckets leave during that backward, and the
// sums are bit for bit what the exchange sends when it starts everything after backward (SumGradients). A
// parameter the armed backward does not reach (`unused`, used only by the first example) sends what the step
// accumulated for it.
TEST(DataParallelTest, GradientBucketsLeaveDuringTheLastBackwardAndSumAsWithoutOverlap) {
  struct RankResult {
    std::vector<torch::Tensor> overlapped, after_backward;
    int64_t buckets = 0, started_in_backward = 0;
    std::vector<double> losses;
  };
  std::vector<RankResult> out(2);
  const std::vector<absl::Status> results = OnRanks(2, [&](DataParallelGroup& g) -> absl::Status {
    g.set_bucket_bytes(256);  // 64 floats a bucket: the network's 7 tensors travel in several buckets
    torch::manual_seed(0);
    torch::nn::Sequential net(torch::nn::Linear(4, 8), torch::nn::Tanh(), torch::nn::Linear(8, 8), torch::nn::Tanh(),
                              torch::nn::Linear(8, 1));
    torch::Tensor unused = torch::ones({3}, torch::requires_grad());
    std::vector<torch::Tensor> parameters{unused};  // first: buckets run in reverse, so it is in the last bucket
    for (const torch::Tensor& p : net->parameters()) parameters.push_back(p);
    if (absl::Status s = BroadcastModule(&g, *net, "weights"); !s.ok()) return s;
    const auto backward_passes = [&](GradientExchange* exchange) {
      for (torch::Tensor& p : parameters) p.mutable_grad() = torch::Tensor();
      const torch::Tensor x = torch::linspace(-1, 1, 32).reshape({8, 4}) * (g.rank() + 1);
      (net->forward(x).pow(2).mean() + unused.sum() * (g.rank() + 2)).backward();
      if (exchange != nullptr) exchange->ArmLastBackward();
      net->forward(x * 0.5).pow(2).mean().backward();
    };
    GradientExchange exchange(&g, parameters);
    RankResult& r = out[g.rank()];
    for (int step = 0; step < 2; ++step) {  // a second step: the exchange is ready again after Finish
      backward_passes(&exchange);
      std::vector<double> scalars{1.0 + g.rank()};
      if (absl::Status s = exchange.Finish(scalars, absl::OkStatus(), "overlapped"); !s.ok()) return s;
      r.losses.push_back(scalars[0]);
    }
    for (const torch::Tensor& p : parameters) r.overlapped.push_back(p.grad().clone());
    r.buckets = exchange.bucket_count();
    r.started_in_backward = exchange.buckets_started_in_backward();
    backward_passes(nullptr);
    std::vector<double> none;
    if (absl::Status s = SumGradients(&g, parameters, none, absl::OkStatus(), "after backward"); !s.ok()) return s;
    for (const torch::Tensor& p : parameters) r.after_backward.push_back(p.grad().clone());
    return absl::OkStatus();
  });
  for (const absl::Status& s : results) ASSERT_TRUE(s.ok()) << s;
  for (const RankResult& r : out) {
    EXPECT_GE(r.buckets, 3);
    // Every bucket but the last, which holds `unused`, left during backward (buckets start in order: one that
    // waits for a parameter backward never reaches holds back the ones after it until Finish).
    EXPECT_EQ(r.started_in_backward, 2 * (r.buckets - 1));
    EXPECT_THAT(r.losses, ::testing::ElementsAre(3.0, 3.0));
    ASSERT_EQ(r.overlapped.size(), r.after_backward.size());
    for (size_t i = 0; i < r.overlapped.size(); ++i) {
      EXPECT_TRUE(torch::equal(r.overlapped[i], r.after_backward[i])) << i;
      EXPECT_TRUE(torch::equal(r.overlapped[i], out[0].overlapped[i])) << i;
    }
    EXPECT_TRUE(torch::allclose(r.overlapped.front(), torch::full({3}, 5.0f)));  // 2 + 3 from the first backward
  }
}

// A rank with no example in a step (a short last step) arms nothing and runs no backward: the exchange still sends
// its zeros, and both ranks get the other's gradient.
TEST(DataParallelTest, ARankWithoutABackwardStillTakesPartInTheExchange) {
  std::vector<float> grads(2);
  const std::vector<absl::Status> results = OnRanks(2, [&](DataParallelGroup& g) -> absl::Status {
    g.set_bucket_bytes(16);
    torch::Tensor a = torch::zeros({4}, torch::requires_grad()), b = torch::zeros({4}, torch::requires_grad());
    GradientExchange exchange(&g, {a, b});
    if (g.rank() == 0) {
      exchange.ArmLastBackward();
      (a.sum() * 3 + b.sum()).backward();
    }
    std::vector<double> scalars{0.0};
    if (absl::Status s = exchange.Finish(scalars, absl::OkStatus(), "short step"); !s.ok()) return s;
    grads[g.rank()] = a.grad()[2].item<float>() + 10 * b.grad()[0].item<float>();
    return absl::OkStatus();
  });
  for (const absl::Status& s : results) ASSERT_TRUE(s.ok()) << s;
  EXPECT_FLOAT_EQ(grads[0], 13.0f);
  EXPECT_FLOAT_EQ(grads[1], 13.0f);
}

TEST(DataParallelTest, AFailedStepStopsEveryRankWithItsReason) {
  const std::vector<absl::Status> results = OnRanks(2, [&](DataParallelGroup& g) -> absl::Status {
    torch::Tensor p = torch::zeros({3}, torch::requires_grad());
    std::vector<double> scalars{0.0};
    const absl::Status local = g.rank() == 1 ? absl::InternalError("out of memory on this rank") : absl::OkStatus();
    return SumGradients(&g, {p}, scalars, local, "gradients");
  });
  EXPECT_TRUE(absl::IsInternal(results[1])) << results[1];
  EXPECT_TRUE(absl::IsAborted(results[0])) << results[0];
  EXPECT_THAT(results[0].message(), HasSubstr("rank 1 failed: INTERNAL: out of memory on this rank"));
}

TEST(DataParallelTest, RootSharesBytesOrItsError) {
  std::vector<std::string> got(3);
  const std::vector<absl::Status> results = OnRanks(3, [&](DataParallelGroup& g) -> absl::Status {
    absl::StatusOr<std::string> shared =
        g.ShareFromRoot("blob", g.is_root() ? std::string(3 << 20, 'x') : std::string("ignored"), "blob");
    if (!shared.ok()) return shared.status();
    got[g.rank()] = *shared;
    absl::StatusOr<std::string> error = g.ShareFromRoot(
        "bad", g.is_root() ? absl::StatusOr<std::string>(absl::NotFoundError("no such file")) : std::string(), "file");
    if (g.is_root()) return absl::IsNotFound(error.status()) ? absl::OkStatus() : error.status();
    return absl::IsFailedPrecondition(error.status()) &&
                   absl::StrContains(error.status().message(), "rank 0 could not provide the file")
               ? absl::OkStatus()
               : absl::InternalError(error.status().ToString());
  });
  for (const absl::Status& s : results) EXPECT_TRUE(s.ok()) << s;
  for (const std::string& g : got) EXPECT_EQ(g, std::string(3 << 20, 'x'));
}

TEST(DataParallelTest, SettingsThatDifferFromRankZerosAreRefused) {
  const std::vector<absl::Status> results = OnRanks(2, [&](DataParallelGroup& g) {
    return g.AgreeWithRoot("k", g.rank() == 0 ? "epochs 150" : "epochs 100", "training options");
  });
  for (const absl::Status& s : results) {  // every rank stops with the reason, none times out on the others
    EXPECT_TRUE(absl::IsFailedPrecondition(s)) << s;
    EXPECT_THAT(s.message(), HasSubstr("rank 1 disagrees with rank 0 on the training options"));
  }
}

TEST(DataParallelTest, AgreeingRanksGoOn) {
  const std::vector<absl::Status> results =
      OnRanks(3, [&](DataParallelGroup& g) { return g.AgreeWithRoot("k", "same", "training options"); });
  for (const absl::Status& s : results) EXPECT_TRUE(s.ok()) << s;
}

TEST(DataParallelTest, RankThatNeverJoinsIsNamed) {
  Stopwatch watch;
  absl::StatusOr<std::shared_ptr<DataParallelGroup>> group = DataParallelGroup::Join(Loopback(0, 3, FreePort(), 1.5));
  EXPECT_TRUE(absl::IsUnavailable(group.status())) << group.status();
  EXPECT_THAT(group.status().message(), HasSubstr("ranks 1, 2 of 3 did not join within 1.5 s"));
  EXPECT_LT(watch.Seconds(), 10);
}

TEST(DataParallelTest, OneRankIsNotAGroup) {
  EXPECT_TRUE(absl::IsInvalidArgument(DataParallelGroup::Join(Loopback(0, 1, FreePort())).status()));
}

using Finished = testing::CommandResult;
Finished RunShell(const std::string& command) { return testing::RunCommand(command + " 2>&1"); }

TEST(DataParallelTest, KilledRankFailsTheOtherWithinTheTimeoutNamingIt) {
  const int port = FreePort();
  const double timeout = 10;
  const std::string base = std::string(MESHAE_RANK_PROCESS) + " ";
  Finished survivor, victim;
  Stopwatch watch;
  std::thread rank1([&] {
    victim = RunShell(base + "1 2 " + std::to_string(port) + " 10 1000 3");
  });
  survivor = RunShell(base + "0 2 " + std::to_string(port) + " 10 1000");
  const double seconds = watch.Seconds();
  rank1.join();
  EXPECT_EQ(victim.exit_code, 9) << victim.output;
  EXPECT_EQ(survivor.exit_code, 2) << survivor.output;
  EXPECT_THAT(survivor.output, HasSubstr("step 3 sum 2"));
  EXPECT_THAT(survivor.output, HasSubstr("rank 1 vanished"));
  EXPECT_THAT(survivor.output, HasSubstr("rank 0 of 2"));
  EXPECT_LT(seconds, timeout + 10) << survivor.output;
}

TEST(DataParallelTest, KilledRankZeroIsNamedByTheOthers) {
  const int port = FreePort();
  const std::string base = std::string(MESHAE_RANK_PROCESS) + " ";
  Finished victim;
  std::thread rank0([&] { victim = RunShell(base + "0 2 " + std::to_string(port) + " 10 1000 3"); });
  const Finished survivor = RunShell(base + "1 2 " + std::to_string(port) + " 10 1000");
  rank0.join();
  EXPECT_EQ(victim.exit_code, 9) << victim.output;
  EXPECT_EQ(survivor.exit_code, 2) << survivor.output;
  EXPECT_THAT(survivor.output, HasSubstr("rank 0 vanished"));
}

}  // namespace
}  // namespace meshae::distributed
