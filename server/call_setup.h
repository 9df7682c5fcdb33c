// What every meshae.v1 call does around its own work, written once (docs/design.md section 9): a request id and
// one log line when it ends, the bearer-token check, the handler's cheap request checks on the gRPC thread, the
// heavy part on the bounded WorkerPool (a full queue answers RESOURCE_EXHAUSTED at once), a CancelCheck that stops
// the work between stages when the client cancels or the deadline passes, and every refusal through the one
// absl -> gRPC status mapping (wire/status_convert.h).
#pragma once

#include <chrono>
#include <functional>
#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "core/service/latent_service.h"
#include "server/auth.h"
#include "server/worker_pool.h"

namespace meshae::server {

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point start);

// Told of the end of every call (the metrics, server/metrics.h). Thread-safe.
class CallObserver {
 public:
  virtual ~CallObserver() = default;
  virtual void CallEnded(const std::string& method, absl::StatusCode code, double seconds) const = 0;
};

// Per-call bookkeeping (request id, method, peer, start time) and the one log line at the end, also told to the
// observer when there is one.
class CallLog {
 public:
  CallLog(std::string method, grpc::CallbackServerContext* context, const CallObserver* observer = nullptr);
  void Log(const absl::Status& status) const;
  const std::string& id() const { return id_; }

 private:
  std::string id_;
  std::string method_;
  std::string peer_;
  const CallObserver* observer_;
  Clock::time_point start_ = Clock::now();
};

// Stops work between stages when the client has gone (Cancelled) or the deadline has passed (DeadlineExceeded).
CancelCheck MakeCancelCheck(grpc::CallbackServerContext* context);

absl::Status BusyError(const WorkerPool& pool);  // ResourceExhausted "server busy: N requests queued"
absl::Status ShuttingDownError();                // Unavailable

// What the handlers share: the auth, the pool and the observer of calls (optional).
struct CallSetup {
  const BearerAuth* auth = nullptr;
  WorkerPool* pool = nullptr;
  const CallObserver* observer = nullptr;
};

enum class RunOn {
  kCallThread,  // cheap work (a lookup): answered on the gRPC thread
  kPool,        // anything that decodes, computes or touches the disk
};

// A request's own checks, run after the auth check and before anything is queued.
using RequestCheck = std::function<absl::Status()>;
// The call's work; its status is the call's. Exceptions become Internal.
using UnaryWork = std::function<absl::Status(const CancelCheck& cancel)>;

// Answers a unary call: auth, `check`, then `work` where `where` says (on the pool weighing `cost` units of its
// queue, RequestCost), and the log line.
grpc::ServerUnaryReactor* AnswerUnary(const CallSetup& setup, const char* method,
                                      grpc::CallbackServerContext* context, RunOn where, const RequestCheck& check,
                                      UnaryWork work, int cost = 1);

// What a request weighs in the pool's queue: 1 unit, plus 1 per kRequestBytesPerUnit of its encoded size. The
// size stands for the meshes it carries (a Draco mesh is ~8 bytes a vertex, so a unit is ~30k vertices), which is
// what the eigensolve and the matching cost grows with; it is known before anything is decoded.
inline constexpr size_t kRequestBytesPerUnit = size_t{256} << 10;
int RequestCost(size_t request_bytes);

// The auth check and then `check` (an empty one passes): the admission of a call that is not unary.
absl::Status Admit(const CallSetup& setup, grpc::CallbackServerContext* context, const RequestCheck& check);

// Runs `run` on the pool; `abandoned` (shutdown) or, when the queue is full, `refused` get the status to finish
// with. Returns whether it was queued.
bool SubmitToPool(WorkerPool& pool, std::function<void()> run, std::function<void(absl::Status)> finish,
                  int cost = 1);

// `work` with exceptions turned into Internal, so that no handler takes the server down.
absl::Status RunGuarded(const std::function<absl::Status()>& work);

}  // namespace meshae::server
