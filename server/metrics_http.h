// A minimal HTTP/1.x listener for the metrics endpoint: GET /metrics answers 200 with what `render` returns; any
// other path 404, any other method 405. One connection at a time on one thread, each bounded in request size and
// time, closed after its answer (Prometheus scrapes one request per connection or keeps it alive; both work).
//
// Why not prometheus-cpp's own Exposer: its HTTP server, civetweb as Debian 12 builds it, starts threads with a
// fixed 100 KiB stack, which is smaller than the static TLS LibTorch brings into the process, so pthread_create
// fails ("Cannot create threads") in every binary that links LibTorch. The exposition format itself is still
// prometheus-cpp's (TextSerializer); only the socket loop is ours.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "absl/status/statusor.h"

namespace meshae::server {

class MetricsHttpServer {
 public:
  using Render = std::function<std::string()>;

  // Listens on `listen` ("HOST:PORT", IPv4 or "localhost"; port 0 picks a free one). InvalidArgument for a bad
  // address; Unavailable naming it when it cannot listen there.
  static absl::StatusOr<std::unique_ptr<MetricsHttpServer>> Start(const std::string& listen, Render render);
  ~MetricsHttpServer();  // stops accepting and joins the thread
  MetricsHttpServer(const MetricsHttpServer&) = delete;
  MetricsHttpServer& operator=(const MetricsHttpServer&) = delete;

  int port() const { return port_; }

 private:
  MetricsHttpServer(int listen_fd, int port, Render render);
  void Serve();
  void Answer(int fd) const;

  const int listen_fd_;
  const int port_;
  const Render render_;
  std::atomic<bool> stopping_{false};
  std::thread thread_;
};

}  // namespace meshae::server
