#include "server/streams.h"

#include <chrono>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "server/proto_convert.h"
#include "wire/status_convert.h"

namespace meshae::server {
namespace {

namespace pb = meshae::v1;

// Streams items computed beforehand, one write at a time (each OnWriteDone starts the next).
class ItemStream final : public grpc::ServerWriteReactor<pb::DecodedItem> {
 public:
  explicit ItemStream(std::shared_ptr<CallLog> log) : log_(std::move(log)) {}

  // From any thread, once.
  void Send(std::vector<pb::DecodedItem> items) {
    items_ = std::move(items);
    next_ = 0;
    WriteNext();
  }
  void FinishWith(const absl::Status& status) {
    status_ = status;
    Finish(wire::ToGrpcStatus(status));
  }

  void OnWriteDone(bool ok) override {
    if (!ok) {
      FinishWith(absl::CancelledError("the client stopped reading the stream"));
      return;
    }
    WriteNext();
  }
  void OnDone() override {
    log_->Log(status_);
    delete this;
  }

 private:
  void WriteNext() {
    if (next_ >= items_.size()) {
      FinishWith(absl::OkStatus());
      return;
    }
    StartWrite(&items_[next_++]);
  }

  std::shared_ptr<CallLog> log_;
  std::vector<pb::DecodedItem> items_;
  size_t next_ = 0;
  absl::Status status_;
};

// One thread per watcher: waits for changes of the operation and writes each new state; ends when the operation
// is done or the client cancels, and releases its slot.
class WatchStream final : public grpc::ServerWriteReactor<pb::Operation> {
 public:
  WatchStream(std::shared_ptr<CallLog> log, std::string id, TrainingJobs* jobs, WatcherSlots* slots)
      : log_(std::move(log)), id_(std::move(id)), jobs_(jobs), slots_(slots) {}

  void Run() {
    std::thread([this] { Loop(); }).detach();
  }
  void FinishWith(const absl::Status& status) {
    status_ = status;
    Finish(wire::ToGrpcStatus(status));
  }

  void OnWriteDone(bool ok) override {
    std::lock_guard<std::mutex> lock(mutex_);
    write_pending_ = false;
    write_ok_ = ok;
    cv_.notify_all();
  }
  void OnCancel() override {
    std::lock_guard<std::mutex> lock(mutex_);
    cancelled_ = true;
    cv_.notify_all();
  }
  void OnDone() override {
    log_->Log(status_);
    delete this;
  }

 private:
  // Writes `message_` and waits for the write to complete; false when the client stopped reading.
  bool WriteAndWait() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      write_pending_ = true;
    }
    StartWrite(&message_);
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait(lock, [this] { return !write_pending_; });
    return write_ok_;
  }

  absl::Status Watch() {
    uint64_t revision = 0;
    for (;;) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (cancelled_) return absl::CancelledError("the watch was cancelled");
      }
      absl::StatusOr<OperationStatus> status = jobs_->WaitForChange(id_, revision, std::chrono::milliseconds(1000));
      if (!status.ok()) return status.status();
      if (status->revision == revision && !status->done()) continue;
      revision = status->revision;
      OperationToProto(*status, &message_);
      if (!WriteAndWait()) return absl::CancelledError("the client stopped reading the stream");
      if (status->done()) return absl::OkStatus();
    }
  }

  void Loop() {
    WatcherSlots* slots = slots_;
    FinishWith(Watch());  // `this` may be deleted from here on
    slots->Release();
  }

  std::shared_ptr<CallLog> log_;
  const std::string id_;
  TrainingJobs* jobs_;
  WatcherSlots* slots_;
  pb::Operation message_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool write_pending_ = false;
  bool write_ok_ = true;
  bool cancelled_ = false;
  absl::Status status_;
};

}  // namespace

grpc::ServerWriteReactor<pb::DecodedItem>* AnswerItemStream(const CallSetup& setup, const char* method,
                                                           grpc::CallbackServerContext* context,
                                                           const RequestCheck& check, ItemCompute compute) {
  auto* stream = new ItemStream(std::make_shared<CallLog>(method, context, setup.observer));
  if (absl::Status admitted = Admit(setup, context, check); !admitted.ok()) {
    stream->FinishWith(admitted);
    return stream;
  }
  const CancelCheck cancel = MakeCancelCheck(context);
  SubmitToPool(
      *setup.pool,
      [compute = std::move(compute), cancel, stream] {
        std::vector<pb::DecodedItem> items;
        const absl::Status status = RunGuarded([&] {
          if (absl::Status s = cancel(); !s.ok()) return s;
          return compute(cancel, &items);
        });
        if (status.ok()) stream->Send(std::move(items)); else stream->FinishWith(status);
      },
      [stream](absl::Status status) { stream->FinishWith(status); });
  return stream;
}

WatcherSlots::~WatcherSlots() {
  std::unique_lock<std::mutex> lock(mutex_);
  idle_.wait(lock, [this] { return active_ == 0; });
}

absl::Status WatcherSlots::Acquire() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (active_ >= max_) {
    return absl::ResourceExhaustedError(absl::StrCat("server busy: ", active_, " operations are being watched"));
  }
  ++active_;
  return absl::OkStatus();
}

void WatcherSlots::Release() {
  std::lock_guard<std::mutex> lock(mutex_);
  --active_;
  idle_.notify_all();
}

grpc::ServerWriteReactor<pb::Operation>* AnswerWatch(const CallSetup& setup, grpc::CallbackServerContext* context,
                                                    const std::string& id, TrainingJobs* jobs, WatcherSlots* slots) {
  auto* stream =
      new WatchStream(std::make_shared<CallLog>("WatchOperation", context, setup.observer), id, jobs, slots);
  const absl::Status admitted = Admit(setup, context, [&]() -> absl::Status {
    if (id.empty()) return absl::InvalidArgumentError("id is empty");
    if (absl::Status known = jobs->Get(id).status(); !known.ok()) return known;
    return slots->Acquire();
  });
  if (!admitted.ok()) {
    stream->FinishWith(admitted);
    return stream;
  }
  stream->Run();
  return stream;
}

}  // namespace meshae::server
