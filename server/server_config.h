// Everything meshae-server is configured with; filled from the command line in main() only (docs/design.md
// section 10: flags are read in main, everything below takes an options struct).
#pragma once

#include <cstdint>
#include <string>

#include "core/mesh/validation.h"

namespace meshae::server {

struct ServerConfig {
  std::string listen;                 // HOST:PORT (port 0: any free port)
  std::string model_store;
  std::string data_root;              // empty: no server datasets
  int workers = 2;
  int queue = -1;                     // -1: 2 x workers
  std::string token_file;
  std::string tls_cert, tls_key, tls_client_ca;
  int64_t max_message_bytes = int64_t{64} << 20;
  int64_t max_vertices = MeshLimits{}.max_vertices;
  int64_t max_faces = MeshLimits{}.max_faces;
  int64_t cache_bytes = int64_t{1} << 30;
  double rescan_seconds = 5;
  double shutdown_grace_seconds = 10;
  // The bound on the whole shutdown: what still runs then is abandoned and the process exits (status 3); < 0:
  // the grace plus 15 s. Calls still running at the end of the grace are cancelled, and their work stops at its
  // next cancellation point, so this is only reached by work that has none (a factorisation, a disk write).
  double shutdown_limit_seconds = -1;
  std::string metrics_listen;         // HOST:PORT of the Prometheus /metrics endpoint; empty: none
  std::string log_level = "info";
  int max_watchers = 64;
  int torch_threads = 0;              // LibTorch + BLAS threads; 0: max(1, hardware concurrency / workers)
  // The networks' products for inference: "model" (each model in the precision it was trained in, float32 where
  // this CPU only emulates bfloat16), "float32" or "bfloat16" (every model).
  std::string matmul_precision = "model";
};

}  // namespace meshae::server
