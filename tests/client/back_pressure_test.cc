// The client under the server's back-pressure (issue 21), against an in-process fake meshae.v1 server that admits at
// most `max_admitted` concurrent Encodes and refuses the rest exactly as the real server does when its queue is
// full (RESOURCE_EXHAUSTED "server busy: N requests queued", server/call_setup.cc BusyError, no trailing metadata):
// RunBatch finishes every input the server can take and fails only what is not retryable; Train is sent again after
// a busy refusal or a refused connection, and never after an answer that may follow an accepted job.
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <deque>
#include <mutex>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/strings/str_cat.h"
#include "client/batch_runner.h"
#include "client/meshae_client.h"
#include "client/retry_policy.h"
#include "tests/client/strip_mesh.h"
#include "core/mesh/draco_codec.h"
#include "meshae/v1/meshae.grpc.pb.h"

namespace meshae::client {
namespace {

namespace pb = ::meshae::v1;
using std::chrono::milliseconds;

// The fake refuses meshes of these vertex counts as the real server would: a broken mesh (InvalidArgument) and a
// mesh over the vertex cap (RESOURCE_EXHAUSTED, but a cap: not the busy refusal).
constexpr int kBrokenMeshVertices = 7;
constexpr int kOverCapMeshVertices = 9;


class BusyFakeMeshae final : public pb::Meshae::Service {
 public:
  grpc::Status Encode(grpc::ServerContext*, const pb::EncodeRequest* request, pb::EncodeResponse* response) override {
    const int admitted = in_flight_.fetch_add(1) + 1;
    if (admitted > max_admitted) {
      in_flight_.fetch_sub(1);
      ++busy_answers;
      // Word for word what server/call_setup.cc BusyError sends.
      return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                          absl::StrCat("server busy: ", admitted - 1, " requests queued"));
    }
    int seen = most_in_flight.load();
    while (admitted > seen && !most_in_flight.compare_exchange_weak(seen, admitted)) {
    }
    std::this_thread::sleep_for(encode_time);
    in_flight_.fetch_sub(1);
    ++encodes_run;
    absl::StatusOr<TriMesh> mesh = DecodeDraco(request->mesh().draco());
    if (!mesh.ok()) return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "mesh: bad Draco stream");
    if (mesh->V.rows() == kBrokenMeshVertices) {
      return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "invalid mesh: degenerate faces: 2");
    }
    if (mesh->V.rows() == kOverCapMeshVertices) {
      return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                          "mesh: decoded Draco mesh has 9 points and 7 faces, over the caps of 8 and 100");
    }
    response->mutable_code()->set_model(request->model().name());
    response->mutable_code()->set_rows(1);
    response->mutable_code()->set_cols(1);
    response->mutable_code()->add_values(static_cast<float>(mesh->V.rows()));
    response->set_vertices(mesh->V.rows());
    return grpc::Status::OK;
  }

  // Answers the scripted statuses first, one per call, then accepts.
  grpc::Status Train(grpc::ServerContext*, const pb::TrainRequest* request, pb::Operation* response) override {
    ++train_calls;
    std::lock_guard<std::mutex> lock(mutex_);
    if (!train_script.empty()) {
      grpc::Status scripted = train_script.front();
      train_script.pop_front();
      return scripted;
    }
    response->set_id("op-" + request->name());
    response->set_state(pb::Operation::PENDING);
    return grpc::Status::OK;
  }

  void ScriptTrain(std::vector<grpc::Status> answers) {
    std::lock_guard<std::mutex> lock(mutex_);
    train_script.assign(answers.begin(), answers.end());
  }

  int max_admitted = 2;
  milliseconds encode_time{20};
  std::atomic<int> busy_answers{0};
  std::atomic<int> encodes_run{0};
  std::atomic<int> most_in_flight{0};
  std::atomic<int> train_calls{0};

 private:
  std::atomic<int> in_flight_{0};
  std::mutex mutex_;
  std::deque<grpc::Status> train_script;
};

std::unique_ptr<grpc::Server> StartServer(BusyFakeMeshae* service, const std::string& address, int* port) {
  grpc::ServerBuilder builder;
  builder.AddListeningPort(address, grpc::InsecureServerCredentials(), port);
  builder.RegisterService(service);
  return builder.BuildAndStart();
}

class BackPressureTest : public testing::Test {
 protected:
  void SetUp() override {
    server_ = StartServer(&service_, "127.0.0.1:0", &port_);
    ASSERT_NE(server_, nullptr);
    client_ = MakeClient(ClientOptions{});
  }
  void TearDown() override {
    if (server_) server_->Shutdown();
  }

  std::unique_ptr<Client> MakeClient(ClientOptions options) {
    options.target = "127.0.0.1:" + std::to_string(port_);
    options.upload_position_bits = 20;
    absl::StatusOr<std::unique_ptr<Client>> client = Client::Create(options);
    EXPECT_TRUE(client.ok()) << client.status();
    return client.ok() ? *std::move(client) : nullptr;
  }

  // Encodes meshes[i] for every i through RunBatch and returns the outcomes in input order.
  std::vector<BatchItemOutcome> EncodeBatch(const std::vector<TriMesh>& meshes, const BatchRunOptions& options,
                                            BatchRunStats* stats) {
    std::vector<BatchItemOutcome> outcomes(meshes.size());
    std::vector<int> finished_count(meshes.size(), 0);
    std::atomic<int> callbacks_at_once{0};
    BatchCallbacks callbacks;
    callbacks.attempt = [&](size_t i) { return client_->Encode(meshes[i], "toy").status(); };
    callbacks.on_finished = [&](const BatchItemOutcome& outcome, const BatchRunStats&) {
      EXPECT_EQ(callbacks_at_once.fetch_add(1), 0) << "callbacks run one at a time";
      outcomes[outcome.index] = outcome;
      ++finished_count[outcome.index];
      callbacks_at_once.fetch_sub(1);
    };
    *stats = RunBatch(meshes.size(), options, callbacks);
    for (size_t i = 0; i < meshes.size(); ++i) EXPECT_EQ(finished_count[i], 1) << "input " << i;
    return outcomes;
  }

  BusyFakeMeshae service_;
  int port_ = 0;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<Client> client_;
};

TEST_F(BackPressureTest, BatchOfTwentyWithEightJobsFinishesEveryInputAgainstTwoAdmitted) {
  std::vector<TriMesh> meshes;
  for (int i = 0; i < 20; ++i) meshes.push_back(Strip(10 + i));
  BatchRunOptions options;  // the CLI's defaults but for the seed
  options.max_in_flight = 8;
  options.seed = 21;
  BatchRunStats stats;
  const std::vector<BatchItemOutcome> outcomes = EncodeBatch(meshes, options, &stats);

  EXPECT_EQ(stats.finished, 20u);
  EXPECT_EQ(stats.succeeded, 20u);
  EXPECT_EQ(stats.failed, 0u);
  for (const BatchItemOutcome& outcome : outcomes) EXPECT_TRUE(outcome.status.ok()) << outcome.status;
  EXPECT_GT(stats.retries, 0);
  EXPECT_EQ(stats.retries, stats.busy_refusals);  // every refusal was sent again, none failed an input
  EXPECT_EQ(stats.busy_refusals, service_.busy_answers.load());
  EXPECT_EQ(service_.encodes_run.load(), 20);
  EXPECT_LE(service_.most_in_flight.load(), 2);
  EXPECT_EQ(stats.max_in_flight, 8);
  EXPECT_LT(stats.lowest_limit, 8);  // it backed off
  EXPECT_GE(stats.limit, 1);
  EXPECT_LE(stats.limit, 8);
  int attempts = 0;
  for (const BatchItemOutcome& outcome : outcomes) attempts += outcome.attempts;
  EXPECT_EQ(attempts, 20 + stats.retries);
}

TEST_F(BackPressureTest, BatchFailsOnlyTheInputsThatCannotBeEncoded) {
  std::vector<TriMesh> meshes;
  for (int i = 0; i < 20; ++i) meshes.push_back(Strip(10 + i));
  meshes[5] = Strip(kBrokenMeshVertices);
  meshes[11] = Strip(kOverCapMeshVertices);
  BatchRunOptions options;
  options.max_in_flight = 8;
  options.seed = 3;
  BatchRunStats stats;
  const std::vector<BatchItemOutcome> outcomes = EncodeBatch(meshes, options, &stats);

  EXPECT_EQ(stats.succeeded, 18u);
  EXPECT_EQ(stats.failed, 2u);
  EXPECT_GT(stats.retries, 0);
  EXPECT_EQ(outcomes[5].status.code(), absl::StatusCode::kInvalidArgument);
  // A cap is RESOURCE_EXHAUSTED too, but not the busy refusal: it fails at its first answer past admission.
  EXPECT_EQ(outcomes[11].status.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(std::string(outcomes[11].status.message()), testing::HasSubstr("over the caps"));
  EXPECT_THAT(std::string(outcomes[11].status.message()), testing::Not(testing::HasSubstr("gave up")));
  for (size_t i = 0; i < outcomes.size(); ++i) {
    if (i != 5 && i != 11) EXPECT_TRUE(outcomes[i].status.ok()) << i << ": " << outcomes[i].status;
  }
}

TEST_F(BackPressureTest, BatchFailsAnInputWhenItsRetryTimeIsSpent) {
  service_.max_admitted = 0;  // busy for ever
  BatchRunOptions options;
  options.max_in_flight = 2;
  options.retry.initial_backoff = milliseconds(10);
  options.retry.max_retry_time = milliseconds(300);
  options.seed = 9;
  BatchRunStats stats;
  const auto start = std::chrono::steady_clock::now();
  const std::vector<BatchItemOutcome> outcomes = EncodeBatch({Strip(10), Strip(11), Strip(12)}, options, &stats);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  EXPECT_EQ(stats.failed, 3u);
  EXPECT_EQ(stats.limit, 1);
  for (const BatchItemOutcome& outcome : outcomes) {
    EXPECT_EQ(outcome.status.code(), absl::StatusCode::kResourceExhausted);
    EXPECT_THAT(std::string(outcome.status.message()),
                testing::AllOf(testing::StartsWith("server busy: "), testing::HasSubstr("(gave up after ")));
    EXPECT_GT(outcome.attempts, 1);
  }
}

TEST_F(BackPressureTest, BatchWithNoRetryTimeFailsARefusedInputAtOnce) {
  service_.max_admitted = 0;
  BatchRunOptions options;
  options.retry = RetryOptions::Disabled();
  BatchRunStats stats;
  const std::vector<BatchItemOutcome> outcomes = EncodeBatch({Strip(10), Strip(11)}, options, &stats);
  EXPECT_EQ(stats.failed, 2u);
  EXPECT_EQ(stats.retries, 0);
  for (const BatchItemOutcome& outcome : outcomes) EXPECT_EQ(outcome.attempts, 1);
}

TEST_F(BackPressureTest, ClientBusyRetriesNeverRetryASizeCap) {
  ClientOptions options;
  options.busy_retries = 5;
  options.initial_backoff = milliseconds(5);
  std::unique_ptr<Client> client = MakeClient(options);
  ASSERT_NE(client, nullptr);
  EXPECT_EQ(client->Encode(Strip(kOverCapMeshVertices), "toy").status().code(),
            absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(service_.encodes_run.load(), 1);
  EXPECT_EQ(service_.busy_answers.load(), 0);
}

TrainRequestData SomeTrainRequest() {
  TrainRequestData request;
  request.name = "shapes";
  request.server_dataset = "synthetic";
  return request;
}

RetryOptions FastRetries() {
  RetryOptions retry;
  retry.initial_backoff = milliseconds(10);
  retry.max_retry_time = milliseconds(10000);
  return retry;
}

TEST_F(BackPressureTest, TrainRetriesBusyAnswersThenSucceeds) {
  service_.ScriptTrain({grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED, "server busy: 1 requests queued"),
                        grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                     "8 training jobs are already queued (limit 8)")});
  std::vector<RetryWait> waits;
  absl::StatusOr<OperationData> op =
      client_->Train(SomeTrainRequest(), FastRetries(), [&](const RetryWait& wait) { waits.push_back(wait); });
  ASSERT_TRUE(op.ok()) << op.status();
  EXPECT_EQ(op->id, "op-shapes");
  EXPECT_EQ(service_.train_calls.load(), 3);
  ASSERT_EQ(waits.size(), 2u);
  EXPECT_EQ(waits[0].reason, RetryReason::kServerBusy);
  EXPECT_EQ(waits[0].retry, 1);
  EXPECT_EQ(waits[1].retry, 2);
  EXPECT_THAT(DescribeRetryWait(waits[0]), testing::StartsWith("server busy, retrying in "));
}

TEST_F(BackPressureTest, TrainDoesNotRetryInvalidArgument) {
  service_.ScriptTrain({grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "no dataset 'synthetic' under the data root")});
  int waits = 0;
  absl::StatusOr<OperationData> op =
      client_->Train(SomeTrainRequest(), FastRetries(), [&](const RetryWait&) { ++waits; });
  EXPECT_EQ(op.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(op.status().message(), "no dataset 'synthetic' under the data root");
  EXPECT_EQ(service_.train_calls.load(), 1);
  EXPECT_EQ(waits, 0);
}

TEST_F(BackPressureTest, TrainIsNotSentAgainAfterAnAnswerThatMayFollowAnAcceptedJob) {
  // A connection lost after the request went out: the server may have queued the job. The client's own UNAVAILABLE
  // retries (max_attempts 4 by default) must not resend it either.
  service_.ScriptTrain({grpc::Status(grpc::StatusCode::UNAVAILABLE, "Socket closed")});
  int waits = 0;
  absl::StatusOr<OperationData> op =
      client_->Train(SomeTrainRequest(), FastRetries(), [&](const RetryWait&) { ++waits; });
  EXPECT_EQ(op.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(service_.train_calls.load(), 1);
  EXPECT_EQ(waits, 0);
  // DEADLINE_EXCEEDED neither.
  service_.ScriptTrain({grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "Deadline Exceeded")});
  EXPECT_EQ(client_->Train(SomeTrainRequest(), FastRetries()).status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_EQ(service_.train_calls.load(), 2);
}

TEST_F(BackPressureTest, TrainWithoutRetryOptionsReturnsTheBusyRefusal) {
  service_.ScriptTrain({grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED, "server busy: 1 requests queued")});
  EXPECT_EQ(client_->Train(SomeTrainRequest()).status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(service_.train_calls.load(), 1);
}

TEST_F(BackPressureTest, TrainRetriesARefusedConnectionUntilTheServerIsUp) {
  // The fixture's port, free again: the client connects to nothing until the server comes back on it.
  server_->Shutdown();
  server_.reset();
  ClientOptions options;
  options.max_attempts = 1;  // the Train retries alone
  std::unique_ptr<Client> client = MakeClient(options);
  ASSERT_NE(client, nullptr);
  BusyFakeMeshae restarted;
  std::unique_ptr<grpc::Server> later;
  std::thread restart([&] {
    std::this_thread::sleep_for(milliseconds(500));
    int port = 0;
    later = StartServer(&restarted, "127.0.0.1:" + std::to_string(port_), &port);
  });
  std::vector<RetryWait> waits;
  absl::StatusOr<OperationData> op =
      client->Train(SomeTrainRequest(), FastRetries(), [&](const RetryWait& wait) { waits.push_back(wait); });
  restart.join();
  ASSERT_NE(later, nullptr);
  EXPECT_TRUE(op.ok()) << op.status();
  EXPECT_EQ(restarted.train_calls.load(), 1);
  ASSERT_FALSE(waits.empty());
  EXPECT_EQ(waits.front().reason, RetryReason::kUnavailable);
  EXPECT_TRUE(IsUnavailableBeforeSending(waits.front().status)) << waits.front().status;
  later->Shutdown();
}

}  // namespace
}  // namespace meshae::client
