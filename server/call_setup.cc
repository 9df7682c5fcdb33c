#include "server/call_setup.h"

#include <algorithm>
#include <atomic>
#include <exception>
#include <random>
#include <utility>

#include <spdlog/spdlog.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "wire/status_convert.h"

namespace meshae::server {
namespace {

std::string NewRequestId() {
  static const std::string prefix = [] {
    std::random_device rd;
    return absl::StrFormat("%06x", rd() & 0xffffff);
  }();
  static std::atomic<uint64_t> counter{0};
  return absl::StrCat(prefix, "-", ++counter);
}

}  // namespace

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

CallLog::CallLog(std::string method, grpc::CallbackServerContext* context, const CallObserver* observer)
    : id_(NewRequestId()), method_(std::move(method)), peer_(context->peer()), observer_(observer) {}

void CallLog::Log(const absl::Status& status) const {
  const double seconds = SecondsSince(start_);
  if (observer_ != nullptr) observer_->CallEnded(method_, status.code(), seconds);
  const double ms = seconds * 1000.0;
  if (status.ok()) {
    spdlog::info("[{}] {} peer={} code=OK {:.1f} ms", id_, method_, peer_, ms);
  } else {
    spdlog::warn("[{}] {} peer={} code={} {:.1f} ms: {}", id_, method_, peer_, static_cast<int>(status.code()), ms,
                 std::string(status.message()));
  }
}

CancelCheck MakeCancelCheck(grpc::CallbackServerContext* context) {
  const auto deadline = context->deadline();
  return [context, deadline]() -> absl::Status {
    // A passed deadline also cancels the call: check it first so that the log names the right reason.
    if (deadline != std::chrono::system_clock::time_point::max() && std::chrono::system_clock::now() >= deadline) {
      return absl::DeadlineExceededError("the deadline passed before the work finished");
    }
    if (context->IsCancelled()) return absl::CancelledError("the call was cancelled");
    return absl::OkStatus();
  };
}

absl::Status BusyError(const WorkerPool& pool) {
  return absl::ResourceExhaustedError(absl::StrCat("server busy: ", pool.queued(), " requests queued"));
}

absl::Status ShuttingDownError() { return absl::UnavailableError("the server is shutting down"); }

absl::Status RunGuarded(const std::function<absl::Status()>& work) {
  try {
    return work();
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("unexpected error: ", e.what()));
  }
}

absl::Status Admit(const CallSetup& setup, grpc::CallbackServerContext* context, const RequestCheck& check) {
  if (absl::Status denied = setup.auth->Check(*context); !denied.ok()) return denied;
  return check ? check() : absl::OkStatus();
}

int RequestCost(size_t request_bytes) {
  return 1 + static_cast<int>(std::min<size_t>(request_bytes / kRequestBytesPerUnit, 1 << 20));
}

bool SubmitToPool(WorkerPool& pool, std::function<void()> run, std::function<void(absl::Status)> finish, int cost) {
  const bool queued = pool.TrySubmit(std::move(run), [finish] { finish(ShuttingDownError()); }, cost);
  if (!queued) finish(BusyError(pool));
  return queued;
}

grpc::ServerUnaryReactor* AnswerUnary(const CallSetup& setup, const char* method,
                                      grpc::CallbackServerContext* context, RunOn where, const RequestCheck& check,
                                      UnaryWork work, int cost) {
  auto log = std::make_shared<CallLog>(method, context, setup.observer);
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  auto finish = [reactor, log](const absl::Status& status) {
    log->Log(status);
    reactor->Finish(wire::ToGrpcStatus(status));
  };
  if (absl::Status admitted = Admit(setup, context, check); !admitted.ok()) {
    finish(admitted);
    return reactor;
  }
  const CancelCheck cancel = MakeCancelCheck(context);
  auto run = [work = std::move(work), cancel, finish] {
    finish(RunGuarded([&] {
      if (absl::Status s = cancel(); !s.ok()) return s;  // the client may have gone while the call was queued
      return work(cancel);
    }));
  };
  if (where == RunOn::kCallThread) {
    run();
  } else {
    SubmitToPool(*setup.pool, std::move(run), finish, cost);
  }
  return reactor;
}

}  // namespace meshae::server
