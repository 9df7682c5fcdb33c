#include "server/meshae_service.h"

#include <chrono>
#include <filesystem>
#include <memory>
#include <random>
#include <thread>
#include <utility>
#include <vector>

#include <spdlog/spdlog.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/status_macros.h"
#include "core/common/timer.h"
#include "core/service/model_trainer.h"
#include "server/status_convert.h"
#include "server/training_data.h"

namespace meshae::server {

namespace pb = meshae::v1;
using Clock = std::chrono::steady_clock;

namespace {

std::string NewRequestId() {
  static const std::string prefix = [] {
    std::random_device rd;
    return absl::StrFormat("%06x", rd() & 0xffffff);
  }();
  static std::atomic<uint64_t> counter{0};
  return absl::StrCat(prefix, "-", ++counter);
}

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Stops work between stages when the client has gone or the deadline has passed.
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

grpc::Status BusyStatus(const WorkerPool& pool) {
  return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                      absl::StrCat("server busy: ", pool.queued(), " requests queued"));
}

const grpc::Status kShuttingDown(grpc::StatusCode::UNAVAILABLE, "the server is shutting down");

absl::Status CheckModelPresent(const pb::ModelRef& ref) {
  if (ref.name().empty()) return absl::InvalidArgumentError("model name is required");
  if (ref.version() < 0) return absl::InvalidArgumentError(absl::StrCat("model version ", ref.version(), " < 0"));
  return absl::OkStatus();
}

absl::Status CheckInputPresent(const pb::LatentInput& input, const std::string& what) {
  if (input.input_case() == pb::LatentInput::INPUT_NOT_SET) {
    return absl::InvalidArgumentError(absl::StrCat(what, " has neither a mesh nor a code"));
  }
  return absl::OkStatus();
}

}  // namespace

struct MeshaeServiceImpl::CallLog {
  std::string id = NewRequestId();
  std::string method;
  std::string peer;
  Clock::time_point start = Clock::now();

  CallLog(std::string m, grpc::CallbackServerContext* context) : method(std::move(m)), peer(context->peer()) {}

  void Log(const grpc::Status& status) const {
    const double ms = SecondsSince(start) * 1000.0;
    if (status.ok()) {
      spdlog::info("[{}] {} peer={} code=OK {:.1f} ms", id, method, peer, ms);
    } else {
      spdlog::warn("[{}] {} peer={} code={} {:.1f} ms: {}", id, method, peer, static_cast<int>(status.error_code()),
                   ms, status.error_message());
    }
  }
};

namespace {

void FinishUnary(grpc::ServerUnaryReactor* reactor, const MeshaeServiceImpl::CallLog& log,
                 const grpc::Status& status) {
  log.Log(status);
  reactor->Finish(status);
}

}  // namespace

// Streams items computed beforehand, one write at a time (each OnWriteDone starts the next).
class MeshaeServiceImpl::ItemStream final : public grpc::ServerWriteReactor<pb::DecodedItem> {
 public:
  explicit ItemStream(std::shared_ptr<CallLog> log) : log_(std::move(log)) {}

  // From any thread, once.
  void Send(std::vector<pb::DecodedItem> items) {
    items_ = std::move(items);
    next_ = 0;
    WriteNext();
  }
  void FinishWith(const grpc::Status& status) {
    status_ = status;
    Finish(status);
  }

  void OnWriteDone(bool ok) override {
    if (!ok) {
      FinishWith(grpc::Status(grpc::StatusCode::CANCELLED, "the client stopped reading the stream"));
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
      FinishWith(grpc::Status::OK);
      return;
    }
    StartWrite(&items_[next_++]);
  }

  std::shared_ptr<CallLog> log_;
  std::vector<pb::DecodedItem> items_;
  size_t next_ = 0;
  grpc::Status status_;
};

// One thread per watcher: waits for changes of the operation and writes each new state; ends when the operation
// is done or the client cancels.
class MeshaeServiceImpl::WatchStream final : public grpc::ServerWriteReactor<pb::Operation> {
 public:
  WatchStream(MeshaeServiceImpl* service, std::shared_ptr<CallLog> log, std::string id)
      : service_(service), log_(std::move(log)), id_(std::move(id)) {}

  void Run() {
    std::thread([this] { Loop(); }).detach();
  }
  void FinishNow(const grpc::Status& status) {
    status_ = status;
    Finish(status);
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
  void Loop() {
    MeshaeServiceImpl* service = service_;
    uint64_t revision = 0;
    grpc::Status final_status = grpc::Status::OK;
    for (;;) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (cancelled_) {
          final_status = grpc::Status(grpc::StatusCode::CANCELLED, "the watch was cancelled");
          break;
        }
      }
      auto status = service->jobs_->WaitForChange(id_, revision, std::chrono::milliseconds(1000));
      if (!status.ok()) {
        final_status = ToGrpcStatus(status.status());
        break;
      }
      if (status->revision == revision && !status->done()) continue;
      revision = status->revision;
      OperationToProto(*status, &message_);
      {
        std::lock_guard<std::mutex> lock(mutex_);
        write_pending_ = true;
      }
      StartWrite(&message_);
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [this] { return !write_pending_; });
        if (!write_ok_) {
          final_status = grpc::Status(grpc::StatusCode::CANCELLED, "the client stopped reading the stream");
          break;
        }
      }
      if (status->done()) break;
    }
    FinishNow(final_status);  // `this` may be deleted from here on
    std::lock_guard<std::mutex> lock(service->watchers_mutex_);
    --service->active_watchers_;
    service->watchers_done_.notify_all();
  }

  MeshaeServiceImpl* service_;
  std::shared_ptr<CallLog> log_;
  const std::string id_;
  pb::Operation message_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool write_pending_ = false;
  bool write_ok_ = true;
  bool cancelled_ = false;
  grpc::Status status_;
};

MeshaeServiceImpl::MeshaeServiceImpl(LatentService* latent, TrainingJobs* jobs, ModelStore* store,
                                     WorkerPool* pool, MeshaeServiceOptions options)
    : latent_(latent),
      jobs_(jobs),
      store_(store),
      pool_(pool),
      options_(std::move(options)),
      auth_(options_.token) {}

MeshaeServiceImpl::~MeshaeServiceImpl() {
  std::unique_lock<std::mutex> lock(watchers_mutex_);
  watchers_done_.wait(lock, [this] { return active_watchers_ == 0; });
}

grpc::ServerUnaryReactor* MeshaeServiceImpl::RunOnPool(grpc::CallbackServerContext* context,
                                                       std::shared_ptr<CallLog> log,
                                                       std::function<absl::Status()> work) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  const bool queued = pool_->TrySubmit(
      [reactor, log, work = std::move(work)] {
        absl::Status status;
        try {
          status = work();
        } catch (const std::exception& e) {
          status = absl::InternalError(absl::StrCat("unexpected error: ", e.what()));
        }
        FinishUnary(reactor, *log, ToGrpcStatus(status));
      },
      [reactor, log] { FinishUnary(reactor, *log, kShuttingDown); });
  if (!queued) FinishUnary(reactor, *log, BusyStatus(*pool_));
  return reactor;
}

// ---------------------------------------------------------------------------------------------------- Encode

grpc::ServerUnaryReactor* MeshaeServiceImpl::Encode(grpc::CallbackServerContext* context,
                                                    const pb::EncodeRequest* request, pb::EncodeResponse* response) {
  auto log = std::make_shared<CallLog>("Encode", context);
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  grpc::Status denied = auth_.Check(*context);
  absl::Status check = CheckModelPresent(request->model());
  if (check.ok() && request->mesh().draco().empty()) check = absl::InvalidArgumentError("mesh is empty");
  if (!denied.ok() || !check.ok()) {
    FinishUnary(reactor, *log, denied.ok() ? ToGrpcStatus(check) : denied);
    return reactor;
  }
  return RunOnPool(context, log, [this, context, request, response]() -> absl::Status {
    const CancelCheck cancel = MakeCancelCheck(context);
    MESHAE_RETURN_IF_ERROR(cancel());
    const auto t0 = Clock::now();
    MESHAE_ASSIGN_OR_RETURN(TriMesh mesh, MeshFromProto(request->mesh(), options_.convert));
    const double decode_input = SecondsSince(t0);
    MESHAE_RETURN_IF_ERROR(cancel());
    MESHAE_ASSIGN_OR_RETURN(EncodeResult result, latent_->Encode(request->model().name(), request->model().version(),
                                                                 mesh, request->template_category(), cancel));
    MESHAE_RETURN_IF_ERROR(cancel());
    CodeToProto(result.code, response->mutable_code());
    response->set_template_category(result.template_category);
    NormalizationToProto(result.normalization, response->mutable_normalization());
    MatchQualityToProto(result.match_quality, response->mutable_match_quality());
    TimingsToProto(result.seconds, decode_input, 0, response->mutable_timings());
    response->set_vertices(result.vertices);
    return absl::OkStatus();
  });
}

// ---------------------------------------------------------------------------------------------------- Decode

grpc::ServerUnaryReactor* MeshaeServiceImpl::Decode(grpc::CallbackServerContext* context,
                                                    const pb::DecodeRequest* request, pb::DecodeResponse* response) {
  auto log = std::make_shared<CallLog>("Decode", context);
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  grpc::Status denied = auth_.Check(*context);
  if (!denied.ok()) {
    FinishUnary(reactor, *log, denied);
    return reactor;
  }
  // Cheap checks here; the conversion of the code itself is O(size) and bounded by the message size.
  auto code = CodeFromProto(request->code(), options_.convert.max_code_entries);
  absl::Status check = code.status();
  if (check.ok() && request->code().model().empty()) check = absl::InvalidArgumentError("code.model is empty");
  std::optional<SimilarityTransform> denormalize;
  if (check.ok() && request->has_denormalize()) {
    auto t = NormalizationFromProto(request->denormalize(), "denormalize");
    if (t.ok()) denormalize = *t; else check = t.status();
  }
  absl::StatusOr<int> bits = PositionBits(request->draco());
  if (check.ok()) check = bits.status();
  if (!check.ok()) {
    FinishUnary(reactor, *log, ToGrpcStatus(check));
    return reactor;
  }
  return RunOnPool(context, log,
                   [this, context, request, response, code = std::move(*code), denormalize,
                    bits = *bits]() -> absl::Status {
                     const CancelCheck cancel = MakeCancelCheck(context);
                     MESHAE_RETURN_IF_ERROR(cancel());
                     MESHAE_ASSIGN_OR_RETURN(DecodeResult result, latent_->Decode(code, request->template_category(),
                                                                                  denormalize, cancel));
                     MESHAE_RETURN_IF_ERROR(cancel());
                     const auto t0 = Clock::now();
                     MESHAE_ASSIGN_OR_RETURN(std::string draco, MeshToDraco(result.mesh, bits));
                     response->mutable_mesh()->set_draco(std::move(draco));
                     response->set_template_category(result.template_category);
                     response->set_vertices(result.mesh.num_vertices());
                     TimingsToProto(result.seconds, 0, SecondsSince(t0), response->mutable_timings());
                     return absl::OkStatus();
                   });
}

// ---------------------------------------------------------------------------------------- Interpolate, Combine

absl::StatusOr<LatentCode> MeshaeServiceImpl::InputCode(const pb::LatentInput& input, const std::string& model,
                                                        int64_t version, const std::string& template_category,
                                                        const CancelCheck& cancel, const std::string& what,
                                                        std::string* matched_template) const {
  if (input.has_code()) {
    auto code = CodeFromProto(input.code(), options_.convert.max_code_entries);
    if (!code.ok()) return Annotate(code.status(), what);
    // A code must come from the model the request names (and from its version when one is named), and be one
    // that model can decode, also when only codes are returned.
    if (!model.empty() && code->model != model) {
      return absl::FailedPreconditionError(absl::StrCat(what, ": the code is from model '", code->model,
                                                        "', the request names '", model, "'"));
    }
    if (version != 0 && code->model_version != version) {
      return absl::FailedPreconditionError(absl::StrCat(what, ": the code is from version ", code->model_version,
                                                        ", the request names version ", version));
    }
    if (absl::Status s = latent_->CheckCode(*code); !s.ok()) return Annotate(s, what);
    return code;
  }
  MESHAE_ASSIGN_OR_RETURN(TriMesh mesh, MeshFromProto(input.mesh(), options_.convert, what + ".mesh"));
  MESHAE_RETURN_IF_ERROR(cancel());
  auto result = latent_->Encode(model, version, mesh, template_category, cancel);
  if (!result.ok()) return Annotate(result.status(), what);
  if (matched_template != nullptr) *matched_template = result->template_category;
  return std::move(result->code);
}

absl::Status MeshaeServiceImpl::MakeItem(const LatentCode& code, int index, double t,
                                         const std::string& template_category, bool codes_only, int position_bits,
                                         const CancelCheck& cancel, pb::DecodedItem* item) const {
  item->set_index(index);
  item->set_t(t);
  CodeToProto(code, item->mutable_code());
  if (codes_only) {
    item->set_template_category(template_category);
    return absl::OkStatus();
  }
  MESHAE_RETURN_IF_ERROR(cancel());
  MESHAE_ASSIGN_OR_RETURN(DecodeResult result, latent_->Decode(code, template_category, std::nullopt, cancel));
  MESHAE_ASSIGN_OR_RETURN(std::string draco, MeshToDraco(result.mesh, position_bits));
  item->mutable_mesh()->set_draco(std::move(draco));
  item->set_template_category(result.template_category);
  return absl::OkStatus();
}

absl::Status MeshaeServiceImpl::ComputeInterpolation(grpc::CallbackServerContext* context,
                                                     const pb::InterpolateRequest& request,
                                                     std::vector<pb::DecodedItem>* items) const {
  const CancelCheck cancel = MakeCancelCheck(context);
  MESHAE_RETURN_IF_ERROR(cancel());
  MESHAE_ASSIGN_OR_RETURN(int bits, PositionBits(request.draco()));
  std::string model = request.model().name();
  if (model.empty()) model = request.a().has_code() ? request.a().code().model() : request.b().code().model();
  std::string matched;
  MESHAE_ASSIGN_OR_RETURN(LatentCode a, InputCode(request.a(), model, request.model().version(),
                                                  request.template_category(), cancel, "a", &matched));
  MESHAE_RETURN_IF_ERROR(cancel());
  std::string ignored;
  MESHAE_ASSIGN_OR_RETURN(LatentCode b, InputCode(request.b(), model, request.model().version(),
                                                  request.template_category(), cancel, "b", &ignored));
  const std::string decode_template = request.template_category().empty() ? matched : request.template_category();
  const int steps = request.steps();
  items->resize(steps);
  for (int i = 0; i < steps; ++i) {
    MESHAE_RETURN_IF_ERROR(cancel());
    const double t = static_cast<double>(i) / (steps - 1);
    MESHAE_ASSIGN_OR_RETURN(LatentCode z, latent_->Combine({a, b}, {1.0 - t, t}));
    MESHAE_RETURN_IF_ERROR(Annotate(
        MakeItem(z, i, t, decode_template, request.codes_only(), bits, cancel, &(*items)[i]),
        absl::StrCat("item ", i)));
  }
  return absl::OkStatus();
}

absl::Status MeshaeServiceImpl::ComputeCombination(grpc::CallbackServerContext* context,
                                                   const pb::CombineRequest& request,
                                                   std::vector<pb::DecodedItem>* items) const {
  const CancelCheck cancel = MakeCancelCheck(context);
  MESHAE_RETURN_IF_ERROR(cancel());
  MESHAE_ASSIGN_OR_RETURN(int bits, PositionBits(request.draco()));
  std::string model = request.model().name();
  for (int i = 0; model.empty() && i < request.inputs_size(); ++i) {
    if (request.inputs(i).has_code()) model = request.inputs(i).code().model();
  }
  std::vector<LatentCode> codes;
  std::string first_matched;
  for (int i = 0; i < request.inputs_size(); ++i) {
    MESHAE_RETURN_IF_ERROR(cancel());
    std::string matched;
    MESHAE_ASSIGN_OR_RETURN(LatentCode code, InputCode(request.inputs(i), model, request.model().version(),
                                                       request.template_category(), cancel,
                                                       absl::StrCat("inputs[", i, "]"), &matched));
    if (i == 0) first_matched = matched;
    codes.push_back(std::move(code));
  }
  const std::string decode_template =
      request.template_category().empty() ? first_matched : request.template_category();
  items->resize(request.combinations_size());
  for (int c = 0; c < request.combinations_size(); ++c) {
    MESHAE_RETURN_IF_ERROR(cancel());
    const auto& w = request.combinations(c).weights();
    auto z = latent_->Combine(codes, std::vector<double>(w.begin(), w.end()));
    if (!z.ok()) return Annotate(z.status(), absl::StrCat("combinations[", c, "]"));
    MESHAE_RETURN_IF_ERROR(Annotate(
        MakeItem(*z, c, 0.0, decode_template, request.codes_only(), bits, cancel, &(*items)[c]),
        absl::StrCat("combinations[", c, "]")));
  }
  return absl::OkStatus();
}

namespace {

// The common part of Interpolate and Combine: refuse at once (auth or request checks), else compute every item on
// the pool and write them in order; a full queue or a shutdown finishes the stream with its status.
template <typename Compute>
MeshaeServiceImpl::ItemStream* StartItemStream(WorkerPool* pool, MeshaeServiceImpl::ItemStream* stream,
                                                const grpc::Status& denied,
                                                const absl::Status& check, Compute compute) {
  if (!denied.ok() || !check.ok()) {
    stream->FinishWith(denied.ok() ? ToGrpcStatus(check) : denied);
    return stream;
  }
  const bool queued = pool->TrySubmit(
      [compute = std::move(compute), stream] {
        std::vector<pb::DecodedItem> items;
        absl::Status status;
        try {
          status = compute(&items);
        } catch (const std::exception& e) {
          status = absl::InternalError(absl::StrCat("unexpected error: ", e.what()));
        }
        if (status.ok()) stream->Send(std::move(items)); else stream->FinishWith(ToGrpcStatus(status));
      },
      [stream] { stream->FinishWith(kShuttingDown); });
  if (!queued) stream->FinishWith(BusyStatus(*pool));
  return stream;
}

}  // namespace

grpc::ServerWriteReactor<pb::DecodedItem>* MeshaeServiceImpl::Interpolate(grpc::CallbackServerContext* context,
                                                                          const pb::InterpolateRequest* request) {
  auto log = std::make_shared<CallLog>("Interpolate", context);
  auto* stream = new ItemStream(log);
  grpc::Status denied = auth_.Check(*context);
  absl::Status check = CheckInputPresent(request->a(), "a");
  if (check.ok()) check = CheckInputPresent(request->b(), "b");
  if (check.ok() && (request->steps() < 2 || request->steps() > options_.max_steps)) {
    check = absl::InvalidArgumentError(
        absl::StrCat("steps ", request->steps(), " is outside 2..", options_.max_steps));
  }
  if (check.ok() && request->model().name().empty() && !request->a().has_code() && !request->b().has_code()) {
    check = absl::InvalidArgumentError("model name is required");
  }
  if (check.ok()) check = PositionBits(request->draco()).status();
  return StartItemStream(pool_, stream, denied, check, [this, context, request](std::vector<pb::DecodedItem>* items) {
    return ComputeInterpolation(context, *request, items);
  });
}

grpc::ServerWriteReactor<pb::DecodedItem>* MeshaeServiceImpl::Combine(grpc::CallbackServerContext* context,
                                                                      const pb::CombineRequest* request) {
  auto log = std::make_shared<CallLog>("Combine", context);
  auto* stream = new ItemStream(log);
  grpc::Status denied = auth_.Check(*context);
  absl::Status check;
  const int max_inputs = latent_->options().max_combination_inputs;
  if (request->inputs_size() == 0 || request->inputs_size() > max_inputs) {
    check = absl::InvalidArgumentError(
        absl::StrCat(request->inputs_size(), " inputs: expected 1..", max_inputs));
  }
  for (int i = 0; check.ok() && i < request->inputs_size(); ++i) {
    check = CheckInputPresent(request->inputs(i), absl::StrCat("inputs[", i, "]"));
  }
  if (check.ok() && (request->combinations_size() == 0 || request->combinations_size() > options_.max_combinations)) {
    check = absl::InvalidArgumentError(absl::StrCat(request->combinations_size(), " combinations: expected 1..",
                                                    options_.max_combinations));
  }
  for (int c = 0; check.ok() && c < request->combinations_size(); ++c) {
    if (request->combinations(c).weights_size() != request->inputs_size()) {
      check = absl::InvalidArgumentError(absl::StrCat("combinations[", c, "] has ",
                                                      request->combinations(c).weights_size(), " weights for ",
                                                      request->inputs_size(), " inputs"));
    }
  }
  if (check.ok() && request->model().name().empty()) {
    bool any_code = false;
    for (const auto& in : request->inputs()) any_code |= in.has_code();
    if (!any_code) check = absl::InvalidArgumentError("model name is required");
  }
  if (check.ok()) check = PositionBits(request->draco()).status();
  return StartItemStream(pool_, stream, denied, check, [this, context, request](std::vector<pb::DecodedItem>* items) {
    return ComputeCombination(context, *request, items);
  });
}

// ---------------------------------------------------------------------------------------------------- Match

grpc::ServerUnaryReactor* MeshaeServiceImpl::Match(grpc::CallbackServerContext* context,
                                                   const pb::MatchRequest* request, pb::MatchResponse* response) {
  auto log = std::make_shared<CallLog>("Match", context);
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  grpc::Status denied = auth_.Check(*context);
  absl::Status check;
  if (request->source().draco().empty()) check = absl::InvalidArgumentError("source is empty");
  else if (request->target().draco().empty()) check = absl::InvalidArgumentError("target is empty");
  else if (request->model().version() < 0) check = absl::InvalidArgumentError("model version < 0");
  if (!denied.ok() || !check.ok()) {
    FinishUnary(reactor, *log, denied.ok() ? ToGrpcStatus(check) : denied);
    return reactor;
  }
  return RunOnPool(context, log, [this, context, request, response]() -> absl::Status {
    const CancelCheck cancel = MakeCancelCheck(context);
    MESHAE_RETURN_IF_ERROR(cancel());
    const auto t0 = Clock::now();
    MESHAE_ASSIGN_OR_RETURN(TriMesh source, MeshFromProto(request->source(), options_.convert, "source"));
    MESHAE_ASSIGN_OR_RETURN(TriMesh target, MeshFromProto(request->target(), options_.convert, "target"));
    const double decode_input = SecondsSince(t0);
    MESHAE_RETURN_IF_ERROR(cancel());
    MESHAE_ASSIGN_OR_RETURN(MatchResult result, latent_->Match(source, target, request->model().name(),
                                                               request->model().version(), cancel));
    response->mutable_target_to_source()->Assign(result.target_to_source.begin(), result.target_to_source.end());
    response->set_fmap_rows(static_cast<int32_t>(result.C_source_to_target.rows()));
    response->set_fmap_cols(static_cast<int32_t>(result.C_source_to_target.cols()));
    if (request->include_functional_map()) {
      const Eigen::MatrixXd& C = result.C_source_to_target;
      response->mutable_c_source_to_target()->Reserve(static_cast<int>(C.size()));
      for (Eigen::Index r = 0; r < C.rows(); ++r) {
        for (Eigen::Index c = 0; c < C.cols(); ++c) response->add_c_source_to_target(static_cast<float>(C(r, c)));
      }
    }
    MatchQualityToProto(result.quality, response->mutable_quality());
    response->set_method(result.method);
    TimingsToProto(result.seconds, decode_input, 0, response->mutable_timings());
    return absl::OkStatus();
  });
}

// ---------------------------------------------------------------------------------------------------- Train

absl::Status MeshaeServiceImpl::StartTraining(const pb::TrainRequest& request, pb::Operation* response) const {
  TrainSpec spec;
  spec.model_name = request.name();
  spec.kind = request.kind().empty() ? "linear" : request.kind();
  spec.detail = request.detail().empty() ? "none" : request.detail();
  spec.build.k1 = request.k1() == 0 ? 48 : request.k1();
  spec.build.k2 = request.k2() == 0 ? 45 : request.k2();
  bool has_ground_truth = false;
  if (request.data_case() == pb::TrainRequest::kServerDataset) {
    MESHAE_ASSIGN_OR_RETURN(spec.dataset_dir, ResolveServerDataset(options_.data_root, request.server_dataset()));
    auto dataset = LoadDataset(spec.dataset_dir);
    if (!dataset.ok()) return Annotate(dataset.status(), absl::StrCat("server dataset '", request.server_dataset(), "'"));
    has_ground_truth = dataset->ground_truth != GroundTruthKind::kNone;
    spec.dataset_label = request.server_dataset();
    spec.split = request.split();
  } else {
    if (!request.split().empty() && request.split() != "uploaded") {
      return absl::InvalidArgumentError("split: uploaded data has only the split 'uploaded'");
    }
    MESHAE_ASSIGN_OR_RETURN(UploadedData data,
                            WriteUploadedDataset(request.uploaded(), options_.upload_root, options_.convert));
    spec.dataset_dir = data.directory;
    spec.dataset_label = "uploaded";
    spec.split = "uploaded";
    spec.remove_dataset_dir_when_done = true;
    has_ground_truth = data.has_ground_truth;
  }
  const std::string maps = request.maps().empty() ? (has_ground_truth ? "gt" : "axiomatic") : request.maps();
  absl::Status status;
  auto source = ParsePointMapSource(maps);
  if (!source.ok()) status = Annotate(source.status(), "maps");
  if (status.ok()) {
    spec.build.maps = *source;
    if (spec.build.maps == PointMapSource::kGroundTruth && !has_ground_truth) {
      status = absl::FailedPreconditionError("maps 'gt': the training data has no ground truth");
    }
  }
  if (status.ok() && spec.kind == kAutoencoderKind) {
    absl::StatusOr<AutoencoderTrainSettings> settings =
        AutoencoderSettingsFromProto(request.autoencoder(), spec.build.maps == PointMapSource::kGroundTruth);
    if (settings.ok()) {
      spec.autoencoder = settings->config;
      spec.training = settings->training;
    } else {
      status = settings.status();
    }
  }
  const std::string dir = spec.dataset_dir;
  const bool remove = spec.remove_dataset_dir_when_done;
  absl::StatusOr<OperationStatus> started =
      status.ok() ? jobs_->Start(std::move(spec)) : absl::StatusOr<OperationStatus>(status);
  if (!started.ok()) {
    if (remove) {
      std::error_code ec;
      std::filesystem::remove_all(dir, ec);
    }
    return started.status();
  }
  OperationToProto(*started, response);
  return absl::OkStatus();
}

grpc::ServerUnaryReactor* MeshaeServiceImpl::Train(grpc::CallbackServerContext* context,
                                                   const pb::TrainRequest* request, pb::Operation* response) {
  auto log = std::make_shared<CallLog>("Train", context);
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  grpc::Status denied = auth_.Check(*context);
  absl::Status check = CheckModelName(request->name());
  if (check.ok() && request->data_case() == pb::TrainRequest::DATA_NOT_SET) {
    check = absl::InvalidArgumentError("no training data: set server_dataset or uploaded");
  }
  if (check.ok() && (request->k1() < 0 || request->k2() < 0)) {
    check = absl::InvalidArgumentError(absl::StrCat("k1 = ", request->k1(), ", k2 = ", request->k2(), " < 0"));
  }
  const std::string kind = request->kind().empty() ? std::string(kLinearKind) : request->kind();
  if (check.ok() && kind != kLinearKind && kind != kAutoencoderKind) {
    check = absl::InvalidArgumentError(
        absl::StrCat("kind '", request->kind(), "': expected linear or autoencoder"));
  }
  if (check.ok() && request->has_autoencoder()) {
    if (kind != kAutoencoderKind) {
      check = absl::InvalidArgumentError(absl::StrCat("autoencoder: options for kind 'autoencoder', not '", kind, "'"));
    } else {
      // The field checks that need no data (the ground-truth default of the distance loss does not matter here).
      check = AutoencoderSettingsFromProto(request->autoencoder(), true).status();
    }
  }
  if (check.ok() && kind == kAutoencoderKind && !request->detail().empty() && request->detail() != "none") {
    check = absl::InvalidArgumentError(
        absl::StrCat("detail '", request->detail(), "': only linear models have a decoder detail"));
  }
  if (!denied.ok() || !check.ok()) {
    FinishUnary(reactor, *log, denied.ok() ? ToGrpcStatus(check) : denied);
    return reactor;
  }
  // Resolving a server dataset lists a directory; uploaded data is decoded and written: both on the pool.
  return RunOnPool(context, log, [this, request, response] { return StartTraining(*request, response); });
}

// ---------------------------------------------------------------------------------------------- Operations

namespace {

// GetOperation and CancelOperation: cheap, inline, the same checks and answer; only the jobs call differs.
template <typename JobsCall>
grpc::ServerUnaryReactor* AnswerOperation(const char* method, grpc::CallbackServerContext* context,
                                          const BearerAuth& auth, const pb::GetOperationRequest& request,
                                          pb::Operation* response, const JobsCall& call) {
  MeshaeServiceImpl::CallLog log(method, context);
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  grpc::Status status = auth.Check(*context);
  if (status.ok()) {
    auto op = request.id().empty() ? absl::StatusOr<OperationStatus>(absl::InvalidArgumentError("id is empty"))
                                   : call(request.id());
    if (op.ok()) OperationToProto(*op, response);
    status = ToGrpcStatus(op.status());
  }
  FinishUnary(reactor, log, status);
  return reactor;
}

}  // namespace

grpc::ServerUnaryReactor* MeshaeServiceImpl::GetOperation(grpc::CallbackServerContext* context,
                                                          const pb::GetOperationRequest* request,
                                                          pb::Operation* response) {
  return AnswerOperation("GetOperation", context, auth_, *request, response,
                         [this](const std::string& id) { return jobs_->Get(id); });
}

grpc::ServerUnaryReactor* MeshaeServiceImpl::CancelOperation(grpc::CallbackServerContext* context,
                                                             const pb::GetOperationRequest* request,
                                                             pb::Operation* response) {
  return AnswerOperation("CancelOperation", context, auth_, *request, response,
                         [this](const std::string& id) { return jobs_->Cancel(id); });
}

grpc::ServerWriteReactor<pb::Operation>* MeshaeServiceImpl::WatchOperation(grpc::CallbackServerContext* context,
                                                                           const pb::GetOperationRequest* request) {
  auto log = std::make_shared<CallLog>("WatchOperation", context);
  auto* stream = new WatchStream(this, log, request->id());
  grpc::Status status = auth_.Check(*context);
  if (status.ok()) {
    if (request->id().empty()) {
      status = grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "id is empty");
    } else {
      status = ToGrpcStatus(jobs_->Get(request->id()).status());
    }
  }
  if (status.ok()) {
    std::lock_guard<std::mutex> lock(watchers_mutex_);
    if (active_watchers_ >= options_.max_watchers) {
      status = grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                            absl::StrCat("server busy: ", active_watchers_, " operations are being watched"));
    } else {
      ++active_watchers_;
    }
  }
  if (!status.ok()) {
    stream->FinishNow(status);
    return stream;
  }
  stream->Run();
  return stream;
}

// ---------------------------------------------------------------------------------------------------- Models

grpc::ServerUnaryReactor* MeshaeServiceImpl::ListModels(grpc::CallbackServerContext* context,
                                                        const pb::ListModelsRequest* request,
                                                        pb::ListModelsResponse* response) {
  CallLog log("ListModels", context);
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  grpc::Status status = auth_.Check(*context);
  if (status.ok()) {
    for (const auto& model : store_->List()) {
      ModelInfoToProto(*model, store_->Versions(model->manifest.name), latent_->ServedArithmeticOf(*model),
                       response->add_models());
    }
  }
  FinishUnary(reactor, log, status);
  return reactor;
}

grpc::ServerUnaryReactor* MeshaeServiceImpl::GetModel(grpc::CallbackServerContext* context,
                                                      const pb::ModelRef* request, pb::ModelInfo* response) {
  CallLog log("GetModel", context);
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  grpc::Status status = auth_.Check(*context);
  if (status.ok()) {
    absl::Status check = CheckModelPresent(*request);
    if (check.ok()) {
      auto model = store_->Get(request->name(), request->version());
      if (model.ok()) {
        ModelInfoToProto(**model, store_->Versions(request->name()), latent_->ServedArithmeticOf(**model), response);
      }
      check = model.status();
    }
    status = ToGrpcStatus(check);
  }
  FinishUnary(reactor, log, status);
  return reactor;
}

}  // namespace meshae::server
