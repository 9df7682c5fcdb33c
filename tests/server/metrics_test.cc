// ServerMetrics scraped over HTTP as Prometheus would: the call counters and latency histograms by method and code,
// and the gauges read from the pool and the training jobs at scrape time.
#include "server/metrics.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <future>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/service/training_jobs.h"
#include "core/spectral/operator_cache.h"
#include "core/store/model_store.h"
#include "server/worker_pool.h"
#include "tests/server/busy_worker.h"
#include "tests/testing/scratch_dir.h"

namespace meshae::server {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

// `request` sent to 127.0.0.1:port; the whole response, headers included ("" when it cannot connect).
std::string Send(int port, const std::string& request) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    ::close(fd);
    return "";
  }
  (void)!::write(fd, request.data(), request.size());
  std::string response;
  char buffer[4096];
  for (ssize_t n; (n = ::read(fd, buffer, sizeof(buffer))) > 0;) response.append(buffer, static_cast<size_t>(n));
  ::close(fd);
  return response;
}

std::string Scrape(int port) { return Send(port, "GET /metrics HTTP/1.0\r\nHost: localhost\r\n\r\n"); }

TEST(ServerMetricsTest, CallsAndGaugesAreScraped) {
  meshae::testing::ScratchDir scratch("metrics_test");
  auto store = ModelStore::Open(scratch.Sub("store")).value();
  OperatorCache cache;
  TrainingJobs jobs(store.get(), &cache);
  WorkerPool pool(1, 6);
  auto metrics = ServerMetrics::Start("127.0.0.1:0", {&pool, nullptr, &cache, store.get(), &jobs});
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  ASSERT_GT((*metrics)->port(), 0);

  (*metrics)->CallEnded("Encode", absl::StatusCode::kOk, 0.2);
  (*metrics)->CallEnded("Encode", absl::StatusCode::kOk, 3.0);
  (*metrics)->CallEnded("Encode", absl::StatusCode::kResourceExhausted, 0.0001);
  (*metrics)->CallEnded("Decode", absl::StatusCode::kInvalidArgument, 0.01);

  // A busy worker and three units queued behind it.
  testing::BusyWorker busy(pool);
  ASSERT_TRUE(busy.occupied());
  ASSERT_TRUE(pool.TrySubmit([] {}, nullptr, 3));

  const std::string text = Scrape((*metrics)->port());
  busy.Release();
  pool.Shutdown(std::chrono::steady_clock::now() + std::chrono::seconds(5));

  EXPECT_THAT(text, HasSubstr("200 OK"));
  EXPECT_THAT(text, HasSubstr("# TYPE meshae_requests_total counter"));
  EXPECT_THAT(text, HasSubstr(R"(meshae_requests_total{code="OK",method="Encode"} 2)"));
  EXPECT_THAT(text, HasSubstr(R"(meshae_requests_total{code="RESOURCE_EXHAUSTED",method="Encode"} 1)"));
  EXPECT_THAT(text, HasSubstr(R"(meshae_requests_total{code="INVALID_ARGUMENT",method="Decode"} 1)"));
  EXPECT_THAT(text, HasSubstr("# TYPE meshae_request_duration_seconds histogram"));
  EXPECT_THAT(text, HasSubstr(R"(meshae_request_duration_seconds_count{method="Encode"} 3)"));
  EXPECT_THAT(text, HasSubstr(R"(meshae_request_duration_seconds_bucket{method="Encode",le="0.25"} 2)"));
  EXPECT_THAT(text, HasSubstr(R"(meshae_pool_busy_workers{pool="latent"} 1)"));
  EXPECT_THAT(text, HasSubstr(R"(meshae_pool_queued_tasks{pool="latent"} 1)"));
  EXPECT_THAT(text, HasSubstr(R"(meshae_pool_queued_units{pool="latent"} 3)"));
  EXPECT_THAT(text, HasSubstr(R"(meshae_pool_capacity_units{pool="latent"} 6)"));
  EXPECT_THAT(text, Not(HasSubstr(R"(pool="train")")));  // no training pool given
  EXPECT_THAT(text, HasSubstr("meshae_operator_cache_misses_total 0"));
  EXPECT_THAT(text, HasSubstr("meshae_store_models 0"));
  EXPECT_THAT(text, HasSubstr(R"(meshae_training_operations{state="running"} 0)"));
}

TEST(ServerMetricsTest, OnlyGetOfTheMetricsPathIsAnswered) {
  auto metrics = ServerMetrics::Start("127.0.0.1:0", {});
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  const int port = (*metrics)->port();
  EXPECT_THAT(Send(port, "GET / HTTP/1.1\r\nHost: x\r\n\r\n"), HasSubstr("404 Not Found"));
  EXPECT_THAT(Send(port, "POST /metrics HTTP/1.1\r\nContent-Length: 0\r\n\r\n"), HasSubstr("405"));
  EXPECT_THAT(Send(port, "GET /metrics HTTP/1.1\r\nX: " + std::string(20000, 'a') + "\r\n\r\n"),
              HasSubstr("431"));
  EXPECT_THAT(Send(port, "garbage\n\n"), HasSubstr("405"));
  const std::string head = Send(port, "HEAD /metrics?x=1 HTTP/1.1\r\n\r\n");
  EXPECT_THAT(head, HasSubstr("200 OK"));
  EXPECT_THAT(head, Not(HasSubstr("# TYPE")));
  EXPECT_THAT(Scrape(port), HasSubstr("200 OK"));  // still serving after all that
  EXPECT_TRUE(absl::IsInvalidArgument(ServerMetrics::Start("nonsense", {}).status()));
  EXPECT_TRUE(absl::IsInvalidArgument(ServerMetrics::Start("999.1.1.1:0", {}).status()));
}

TEST(ServerMetricsTest, AnAddressInUseIsRefusedNamingIt) {
  auto first = ServerMetrics::Start("127.0.0.1:0", {});
  ASSERT_TRUE(first.ok()) << first.status();
  const std::string taken = "127.0.0.1:" + std::to_string((*first)->port());
  auto second = ServerMetrics::Start(taken, {});
  EXPECT_TRUE(absl::IsUnavailable(second.status())) << second.status();
  EXPECT_THAT(std::string(second.status().message()), HasSubstr(taken));
}

}  // namespace
}  // namespace meshae::server
