// meshae::client::Client (client/meshae_client.h): proto <-> plain types, deadlines, bearer token, retries.
#include "client/meshae_client.h"

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <cmath>
#include <future>
#include <random>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/common/file_util.h"
#include "core/common/status_macros.h"
#include "core/data/dataset.h"
#include "core/data/dataset_ground_truth.h"
#include "core/mesh/draco_codec.h"
#include "core/mesh/mesh_io.h"
#include "meshae/v1/meshae.grpc.pb.h"
#include "meshae/v1/meshae.pb.h"
#include "wire/draco_wire.h"
#include "wire/status_convert.h"

namespace meshae::client {
namespace {

namespace pb = ::meshae::v1;
using Clock = std::chrono::system_clock;

// ---- conversions ----------------------------------------------------------------------------------------------

// The wire's Draco options (wire/draco_wire.h): the caller's vertex and face order kept.
absl::Status ToProto(const TriMesh& mesh, int position_bits, pb::Mesh* out) {
  MESHAE_ASSIGN_OR_RETURN(std::string bytes, wire::EncodeWireMesh(mesh, position_bits));
  out->set_draco(std::move(bytes));
  return absl::OkStatus();
}

absl::StatusOr<TriMesh> FromProto(const pb::Mesh& mesh, int64_t max_bytes) {
  DracoDecodeOptions options;
  options.max_bytes = std::max<int64_t>(max_bytes, options.max_bytes);
  absl::StatusOr<TriMesh> decoded = DecodeDraco(mesh.draco(), options);
  if (!decoded.ok()) return Annotate(decoded.status(), "the server's mesh");
  return decoded;
}

void ToProto(const LatentCodeData& code, pb::LatentCode* out) {
  out->set_model(code.model);
  out->set_model_version(code.model_version);
  out->set_rows(code.rows);
  out->set_cols(code.cols);
  out->mutable_values()->Assign(code.values.begin(), code.values.end());
}

LatentCodeData FromProto(const pb::LatentCode& code) {
  LatentCodeData out;
  out.model = code.model();
  out.model_version = code.model_version();
  out.rows = code.rows();
  out.cols = code.cols();
  out.values.assign(code.values().begin(), code.values().end());
  return out;
}

void ToProto(const Normalization& n, pb::Normalization* out) {
  out->set_center_x(n.center[0]);
  out->set_center_y(n.center[1]);
  out->set_center_z(n.center[2]);
  out->set_scale(n.scale);
}

Normalization FromProto(const pb::Normalization& n) {
  Normalization out;
  out.center[0] = n.center_x();
  out.center[1] = n.center_y();
  out.center[2] = n.center_z();
  out.scale = n.scale();
  return out;
}

MatchQualityData FromProto(const pb::MatchQuality& q) {
  MatchQualityData out;
  out.descriptor_residual = q.descriptor_residual();
  out.orientation_residual = q.orientation_residual();
  out.orthogonality_error = q.orthogonality_error();
  out.score = q.score();
  return out;
}

StageTimingsData FromProto(const pb::StageTimings& t) {
  StageTimingsData out;
  out.decode_input = t.decode_input();
  out.operators = t.operators();
  out.match = t.match();
  out.model = t.model();
  out.encode_output = t.encode_output();
  out.total = t.total();
  out.operators_cached = t.operators_cached();
  return out;
}

OperationData FromProto(const pb::Operation& op) {
  OperationData out;
  out.id = op.id();
  out.state = pb::Operation_State_Name(op.state());
  out.done = op.done();
  out.stage = op.stage();
  out.step = op.step();
  out.total_steps = op.total_steps();
  out.epoch = op.epoch();
  out.epochs = op.epochs();
  out.loss = op.loss();
  out.eta_seconds = op.eta_seconds();
  out.elapsed_seconds = op.elapsed_seconds();
  out.error_code = op.error_code();
  out.error_message = op.error_message();
  out.result_model = op.result().name();
  out.result_version = op.result().version();
  out.model_name = op.model_name();
  out.created_utc = op.created_utc();
  return out;
}

ModelInfoData FromProto(const pb::ModelInfo& m) {
  ModelInfoData out;
  out.name = m.name();
  out.version = m.version();
  out.versions.assign(m.versions().begin(), m.versions().end());
  out.kind = m.kind();
  out.latent_rows = m.latent_rows();
  out.latent_cols = m.latent_cols();
  for (const pb::TemplateInfo& t : m.templates()) {
    out.templates.push_back({t.category(), t.shape_name(), t.vertices(), t.faces()});
  }
  out.config_json = m.config_json();
  out.training_json = m.training_json();
  out.metrics_json = m.metrics_json();
  out.created_utc = m.created_utc();
  out.arithmetic = m.arithmetic();
  return out;
}

absl::Status ToProto(const LatentInputData& in, int position_bits, pb::LatentInput* out) {
  if (in.mesh.has_value() == in.code.has_value()) {
    return absl::InvalidArgumentError("a latent input must be exactly one of a mesh or a code");
  }
  if (in.mesh) return ToProto(*in.mesh, position_bits, out->mutable_mesh());
  MESHAE_RETURN_IF_ERROR(ValidateLatentCode(*in.code));
  ToProto(*in.code, out->mutable_code());
  return absl::OkStatus();
}

absl::StatusOr<DecodedItemData> FromProto(const pb::DecodedItem& item, int64_t max_bytes) {
  DecodedItemData out;
  out.index = item.index();
  out.t = item.t();
  out.code = FromProto(item.code());
  out.template_category = item.template_category();
  if (!item.mesh().draco().empty()) {
    MESHAE_ASSIGN_OR_RETURN(out.mesh, FromProto(item.mesh(), max_bytes));
  }
  return out;
}

// Reads one field-1 varint out of a serialised grpc.health.v1.HealthCheckResponse (message { enum status = 1; }),
// skipping any other field. Hand-decoded because Debian ships no health.proto to generate from.
absl::StatusOr<int> ParseHealthStatus(const std::string& bytes) {
  size_t pos = 0;
  auto varint = [&](uint64_t* value) {
    *value = 0;
    for (int shift = 0; shift < 64 && pos < bytes.size(); shift += 7) {
      const uint8_t b = static_cast<uint8_t>(bytes[pos++]);
      *value |= uint64_t{b & 0x7fu} << shift;
      if (!(b & 0x80)) return true;
    }
    return false;
  };
  int status = 0;  // UNKNOWN when absent (proto3 default)
  while (pos < bytes.size()) {
    uint64_t tag = 0, value = 0;
    if (!varint(&tag)) break;
    const int wire = static_cast<int>(tag & 7);
    if (wire == 0) {
      if (!varint(&value)) break;
      if ((tag >> 3) == 1) status = static_cast<int>(value);
    } else if (wire == 2) {
      if (!varint(&value) || value > bytes.size() - pos) break;
      pos += value;
    } else if (wire == 1) {
      pos += 8;
    } else if (wire == 5) {
      pos += 4;
    } else {
      break;
    }
    if (pos > bytes.size()) break;
  }
  if (pos != bytes.size()) return absl::InternalError("malformed grpc.health.v1.HealthCheckResponse");
  return status;
}

}  // namespace

// ---- Impl -----------------------------------------------------------------------------------------------------

class Client::Impl {
 public:
  Impl(ClientOptions options, std::shared_ptr<grpc::Channel> channel)
      : options_(std::move(options)),
        channel_(std::move(channel)),
        stub_(pb::Meshae::NewStub(channel_)),
        generic_(channel_),
        rng_(std::random_device{}()) {}

  const ClientOptions& options() const { return options_; }

  void Setup(grpc::ClientContext* ctx, std::chrono::milliseconds deadline) const {
    if (deadline.count() > 0) ctx->set_deadline(Clock::now() + deadline);
    if (!options_.token.empty()) ctx->AddMetadata("authorization", "Bearer " + options_.token);
  }

  absl::Status CheckSize(const google::protobuf::Message& request, const char* what) const {
    const size_t bytes = request.ByteSizeLong();
    if (static_cast<int64_t>(bytes) > options_.max_message_bytes) {
      return absl::ResourceExhaustedError(absl::StrCat(
          what, " request is ", bytes, " bytes, over the max message size of ", options_.max_message_bytes,
          " bytes (refused before sending)"));
    }
    return absl::OkStatus();
  }

  // initial_backoff * 2^retry, at most max_ms, times a jitter in [0.5, 1.5).
  std::chrono::milliseconds Backoff(int retry, double max_ms = 10000) {
    double ms = static_cast<double>(options_.initial_backoff.count()) * std::pow(2.0, std::min(retry, 30));
    ms = std::min(ms, max_ms);
    std::lock_guard<std::mutex> lock(rng_mu_);
    std::uniform_real_distribution<double> jitter(0.5, 1.5);
    return std::chrono::milliseconds(static_cast<int64_t>(ms * jitter(rng_)));
  }

  absl::Status Exhausted(const grpc::Status& last, int attempts) const {
    absl::Status s = wire::FromGrpcStatus(last);
    if (s.code() == absl::StatusCode::kUnavailable && attempts > 1) {
      return absl::UnavailableError(absl::StrCat(options_.target, " unavailable after ", attempts,
                                                 " attempts: ", s.message()));
    }
    return s;
  }

  // Runs `call(ctx)` with a fresh context per attempt, retrying UNAVAILABLE (for a call that is not idempotent only
  // the UNAVAILABLE that proves nothing was sent: RetryReasonOf) up to max_attempts, and the server's busy refusal
  // busy_retries times, with backoff.
  template <typename Call>
  absl::Status Unary(std::chrono::milliseconds deadline, Call call,
                     Idempotency idempotency = Idempotency::kIdempotent) {
    const int attempts = std::max(1, options_.max_attempts);
    int unavailable = 0, busy = 0;
    for (;;) {
      grpc::ClientContext ctx;
      Setup(&ctx, deadline);
      const grpc::Status last = call(&ctx);
      const RetryReason reason = RetryReasonOf(wire::FromGrpcStatus(last), idempotency);
      if (reason == RetryReason::kUnavailable) {
        if (++unavailable >= attempts) return Exhausted(last, unavailable);
      } else if (reason == RetryReason::kServerBusy && busy < options_.busy_retries) {
        ++busy;
        // A full queue drains in about one call's time: short waits keep the server busy.
        std::this_thread::sleep_for(Backoff(busy - 1, 1000));
        continue;
      } else {
        return wire::FromGrpcStatus(last);
      }
      std::this_thread::sleep_for(Backoff(unavailable - 1));
    }
  }

  // A server stream: `open(ctx)` returns the reader; `on_message` gets each message (a non-OK status stops the
  // stream). Retried on UNAVAILABLE only while nothing has been received.
  template <typename Message, typename Open, typename OnMessage>
  absl::Status Stream(std::chrono::milliseconds deadline, Open open, OnMessage on_message) {
    const int attempts = std::max(1, options_.max_attempts);
    grpc::Status last;
    for (int attempt = 0; attempt < attempts; ++attempt) {
      if (attempt > 0) std::this_thread::sleep_for(Backoff(attempt - 1));
      grpc::ClientContext ctx;
      Setup(&ctx, deadline);
      std::unique_ptr<grpc::ClientReader<Message>> reader = open(&ctx);
      Message message;
      bool received = false;
      absl::Status handler_status;
      while (reader->Read(&message)) {
        received = true;
        handler_status = on_message(message);
        if (!handler_status.ok()) {
          ctx.TryCancel();
          break;
        }
      }
      last = reader->Finish();
      if (!handler_status.ok()) return handler_status;
      if (received || last.error_code() != grpc::StatusCode::UNAVAILABLE) return wire::FromGrpcStatus(last);
    }
    return Exhausted(last, attempts);
  }

  absl::StatusOr<bool> Health(const std::string& service) {
    if (service.size() > 1024) return absl::InvalidArgumentError("health service name is over 1024 bytes");
    // HealthCheckRequest{service}: field 1, length-delimited (tag 0x0a, varint length, bytes); "" is zero bytes.
    std::string encoded;
    if (!service.empty()) {
      encoded.push_back('\x0a');
      for (size_t n = service.size(); ; n >>= 7) {
        encoded.push_back(static_cast<char>((n & 0x7f) | (n >= 0x80 ? 0x80 : 0)));
        if (n < 0x80) break;
      }
      encoded += service;
    }
    bool serving = false;
    absl::Status status = Unary(options_.deadline, [&](grpc::ClientContext* ctx) {
      grpc::Slice slice(encoded);
      grpc::ByteBuffer request(&slice, 1);
      grpc::ByteBuffer response;
      std::promise<grpc::Status> done;
      generic_.UnaryCall(ctx, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request, &response,
                         [&done](grpc::Status s) { done.set_value(std::move(s)); });
      grpc::Status s = done.get_future().get();
      if (!s.ok()) return s;
      std::vector<grpc::Slice> slices;
      if (!response.Dump(&slices).ok()) return grpc::Status(grpc::StatusCode::INTERNAL, "unreadable health response");
      std::string bytes;
      for (const grpc::Slice& slice : slices) bytes.append(reinterpret_cast<const char*>(slice.begin()), slice.size());
      absl::StatusOr<int> health = ParseHealthStatus(bytes);
      if (!health.ok()) return grpc::Status(grpc::StatusCode::INTERNAL, std::string(health.status().message()));
      serving = *health == 1;  // HealthCheckResponse.ServingStatus.SERVING
      return grpc::Status::OK;
    });
    if (!status.ok()) return status;
    return serving;
  }

  absl::StatusOr<EncodeResult> Encode(const TriMesh& mesh, const std::string& model, int64_t version,
                                      const std::string& template_category) {
    pb::EncodeRequest request;
    request.mutable_model()->set_name(model);
    request.mutable_model()->set_version(version);
    request.set_template_category(template_category);
    MESHAE_RETURN_IF_ERROR(ToProto(mesh, options_.upload_position_bits, request.mutable_mesh()));
    MESHAE_RETURN_IF_ERROR(CheckSize(request, "Encode"));
    pb::EncodeResponse response;
    MESHAE_RETURN_IF_ERROR(Unary(options_.deadline, [&](grpc::ClientContext* ctx) {
      return stub_->Encode(ctx, request, &response);
    }));
    EncodeResult out;
    out.code = FromProto(response.code());
    out.template_category = response.template_category();
    out.normalization = FromProto(response.normalization());
    out.quality = FromProto(response.match_quality());
    out.timings = FromProto(response.timings());
    out.vertices = response.vertices();
    return out;
  }

  absl::StatusOr<DecodeResult> Decode(const LatentCodeData& code, const std::string& template_category,
                                      const std::optional<Normalization>& denormalize, int position_bits) {
    MESHAE_RETURN_IF_ERROR(ValidateLatentCode(code));
    pb::DecodeRequest request;
    ToProto(code, request.mutable_code());
    request.set_template_category(template_category);
    if (denormalize) ToProto(*denormalize, request.mutable_denormalize());
    request.mutable_draco()->set_position_bits(position_bits);
    MESHAE_RETURN_IF_ERROR(CheckSize(request, "Decode"));
    pb::DecodeResponse response;
    MESHAE_RETURN_IF_ERROR(Unary(options_.deadline, [&](grpc::ClientContext* ctx) {
      return stub_->Decode(ctx, request, &response);
    }));
    DecodeResult out;
    MESHAE_ASSIGN_OR_RETURN(out.mesh, FromProto(response.mesh(), options_.max_message_bytes));
    out.template_category = response.template_category();
    return out;
  }

  template <typename Request, typename Open>
  absl::StatusOr<std::vector<DecodedItemData>> DecodedStream(
      const Request& request, const char* what, Open open,
      const std::function<void(const DecodedItemData&)>& on_item) {
    MESHAE_RETURN_IF_ERROR(CheckSize(request, what));
    std::vector<DecodedItemData> items;
    MESHAE_RETURN_IF_ERROR(Stream<pb::DecodedItem>(
        options_.deadline, open, [&](const pb::DecodedItem& item) -> absl::Status {
          MESHAE_ASSIGN_OR_RETURN(DecodedItemData data, FromProto(item, options_.max_message_bytes));
          if (on_item) on_item(data);
          items.push_back(std::move(data));
          return absl::OkStatus();
        }));
    return items;
  }

  absl::StatusOr<std::vector<DecodedItemData>> Interpolate(const LatentInputData& a, const LatentInputData& b,
                                                           const std::string& model, int steps, int64_t version,
                                                           const std::string& template_category, bool codes_only,
                                                           const std::function<void(const DecodedItemData&)>& on_item) {
    pb::InterpolateRequest request;
    request.mutable_model()->set_name(model);
    request.mutable_model()->set_version(version);
    MESHAE_RETURN_IF_ERROR(Annotate(ToProto(a, options_.upload_position_bits, request.mutable_a()), "input a"));
    MESHAE_RETURN_IF_ERROR(Annotate(ToProto(b, options_.upload_position_bits, request.mutable_b()), "input b"));
    request.set_steps(steps);
    request.set_template_category(template_category);
    request.set_codes_only(codes_only);
    return DecodedStream(request, "Interpolate", [&](grpc::ClientContext* ctx) {
      return stub_->Interpolate(ctx, request);
    }, on_item);
  }

  absl::StatusOr<std::vector<DecodedItemData>> Combine(const std::vector<LatentInputData>& inputs,
                                                       const std::vector<std::vector<double>>& weights,
                                                       const std::string& model, int64_t version,
                                                       const std::string& template_category, bool codes_only) {
    pb::CombineRequest request;
    request.mutable_model()->set_name(model);
    request.mutable_model()->set_version(version);
    for (size_t i = 0; i < inputs.size(); ++i) {
      MESHAE_RETURN_IF_ERROR(Annotate(ToProto(inputs[i], options_.upload_position_bits, request.add_inputs()),
                                      absl::StrCat("input ", i)));
    }
    for (const std::vector<double>& w : weights) {
      request.add_combinations()->mutable_weights()->Assign(w.begin(), w.end());
    }
    request.set_template_category(template_category);
    request.set_codes_only(codes_only);
    return DecodedStream(request, "Combine", [&](grpc::ClientContext* ctx) {
      return stub_->Combine(ctx, request);
    }, nullptr);
  }

  absl::StatusOr<MatchResultData> Match(const TriMesh& source, const TriMesh& target, const std::string& model,
                                        int64_t version, bool include_fmap, const std::string& method) {
    pb::MatchRequest request;
    MESHAE_RETURN_IF_ERROR(Annotate(ToProto(source, options_.upload_position_bits, request.mutable_source()),
                                    "source"));
    MESHAE_RETURN_IF_ERROR(Annotate(ToProto(target, options_.upload_position_bits, request.mutable_target()),
                                    "target"));
    if (!model.empty()) {
      request.mutable_model()->set_name(model);
      request.mutable_model()->set_version(version);
    }
    request.set_include_functional_map(include_fmap);
    request.set_method(method);
    MESHAE_RETURN_IF_ERROR(CheckSize(request, "Match"));
    pb::MatchResponse response;
    MESHAE_RETURN_IF_ERROR(Unary(options_.deadline, [&](grpc::ClientContext* ctx) {
      return stub_->Match(ctx, request, &response);
    }));
    MatchResultData out;
    out.target_to_source.assign(response.target_to_source().begin(), response.target_to_source().end());
    if (static_cast<int64_t>(out.target_to_source.size()) != target.num_vertices()) {
      return absl::InternalError(absl::StrCat("the server's map has ", out.target_to_source.size(),
                                              " entries for a target of ", target.num_vertices(), " vertices"));
    }
    out.fmap_rows = response.fmap_rows();
    out.fmap_cols = response.fmap_cols();
    out.C_source_to_target.assign(response.c_source_to_target().begin(), response.c_source_to_target().end());
    out.quality = FromProto(response.quality());
    out.method = response.method();
    out.seconds = response.timings().total();
    return out;
  }

  absl::Status BuildUpload(const TrainRequestData& data, pb::UploadedDataset* out) {
    MESHAE_ASSIGN_OR_RETURN(Dataset dataset, LoadDataset(data.local_dataset_dir));
    const bool rows = dataset.ground_truth == GroundTruthKind::kVtsRows ||
                      dataset.ground_truth == GroundTruthKind::kCanonical;
    bool all_rows = rows;
    int64_t total_bytes = 0;
    for (int i = 0; i < static_cast<int>(dataset.shapes.size()); ++i) {
      const DatasetShape& shape = dataset.shapes[i];
      MESHAE_ASSIGN_OR_RETURN(TriMesh mesh, LoadShapeMesh(dataset, i));
      pb::UploadedShape* up = out->add_shapes();
      up->set_name(shape.name);
      up->set_category(shape.category);
      up->set_is_template(dataset.TemplateOf(i) == i);
      MESHAE_RETURN_IF_ERROR(Annotate(ToProto(mesh, options_.upload_position_bits, up->mutable_mesh()), shape.name));
      if (rows) {
        if (shape.vts_path.empty()) {
          all_rows = false;  // a canonical-only synthetic shape: no rows to send
        } else {
          MESHAE_ASSIGN_OR_RETURN(std::vector<int> ids,
                                  ReadVtsRows(shape.vts_path, dataset.vts_index_base, mesh.num_vertices(),
                                              int64_t{64} << 20));
          up->mutable_correspondence_rows()->Assign(ids.begin(), ids.end());
        }
      }
      total_bytes += static_cast<int64_t>(up->ByteSizeLong());
      if (total_bytes > options_.max_message_bytes) {
        return absl::ResourceExhaustedError(absl::StrCat(
            "the upload of ", data.local_dataset_dir, " passes the max message size of ", options_.max_message_bytes,
            " bytes at shape ", i + 1, " of ", dataset.shapes.size(), " (", shape.name,
            "); train on it with --server-dataset, or raise the server's and the client's limits"));
      }
    }
    if (rows && !all_rows) {
      for (pb::UploadedShape& up : *out->mutable_shapes()) up.clear_correspondence_rows();
    }
    switch (dataset.ground_truth) {
      case GroundTruthKind::kVtsRows:
      case GroundTruthKind::kCanonical: out->set_ground_truth(all_rows ? "rows" : "none"); break;
      case GroundTruthKind::kIdentity: out->set_ground_truth("identity"); break;
      case GroundTruthKind::kNone: out->set_ground_truth("none"); break;
    }
    const DatasetSplit* split = &dataset.splits.front();
    if (!data.split.empty()) {
      MESHAE_ASSIGN_OR_RETURN(split, dataset.Split(data.split));
    }
    for (int t : split->test) out->add_test_shapes(dataset.shapes[t].name);
    return absl::OkStatus();
  }

  absl::StatusOr<OperationData> Train(const TrainRequestData& data, const RetryOptions& retry,
                                      const RetryObserver& on_wait) {
    pb::TrainRequest request;
    request.set_name(data.name);
    if (!data.resume_operation.empty()) {
      if (!data.server_dataset.empty() || !data.local_dataset_dir.empty()) {
        return absl::InvalidArgumentError("a resumed Train takes no dataset: the operation's own is used");
      }
      request.set_resume_operation(data.resume_operation);
    } else if (data.server_dataset.empty() == data.local_dataset_dir.empty()) {
      return absl::InvalidArgumentError("Train needs exactly one of a server dataset name or a local dataset dir");
    } else if (!data.server_dataset.empty()) {
      request.set_server_dataset(data.server_dataset);
      request.set_split(data.split);
    } else {
      MESHAE_RETURN_IF_ERROR(BuildUpload(data, request.mutable_uploaded()));
    }
    request.set_kind(data.kind);
    request.set_maps(data.maps);
    request.set_matcher_model(data.matcher_model);
    if (data.matcher.any_set()) {
      const MatcherOptionsData& m = data.matcher;
      pb::MatcherOptions* o = request.mutable_matcher();
      o->set_k(m.k);
      o->set_width(m.width);
      o->set_blocks(m.blocks);
      o->set_features(m.features);
      o->set_epochs(m.epochs);
      o->set_shapes_per_step(m.shapes_per_step);
      o->set_learning_rate(m.learning_rate);
      o->set_coupling_weight(m.coupling_weight);
      o->set_seed(m.seed);
    }
    request.set_k1(data.k1);
    request.set_k2(data.k2);
    request.set_detail(data.detail);
    if (data.autoencoder.any_set()) {
      const AutoencoderOptionsData& a = data.autoencoder;
      pb::AutoencoderOptions* o = request.mutable_autoencoder();
      o->set_pooling(a.pooling);
      o->set_latent_features(a.latent_features);
      o->set_width(a.width);
      o->set_blocks(a.blocks);
      o->set_epochs(a.epochs);
      o->set_learning_rate(a.learning_rate);
      o->set_lr_step_epochs(a.lr_step_epochs);
      o->set_lr_gamma(a.lr_gamma);
      if (a.distance_loss_weight.has_value()) o->set_distance_loss_weight(*a.distance_loss_weight);
      o->set_distance_loss_form(a.distance_loss_form);
      o->set_loss_reduction(a.loss_reduction);
      o->set_seed(a.seed);
      o->set_dropout(a.dropout);
      o->set_dropout_probability(a.dropout_probability);
      o->set_augment_rotation_axis(a.augment_rotation_axis);
      o->set_augment_scale(a.augment_scale);
      o->set_weight_average_decay(a.weight_average_decay);
      o->set_xyz_in_code(a.xyz_in_code);
      o->set_matmul_precision(a.matmul_precision);
      o->set_k_eig(a.k_eig);
    }
    MESHAE_RETURN_IF_ERROR(CheckSize(request, "Train"));
    // Train is not idempotent: an accepted Train is a training job, and sending it again would start a second one.
    // Both retry loops (Unary's quick one for a refused connection and CallWithRetry's) therefore take
    // kNotIdempotent, which retries only answers that prove the server did not take the request.
    pb::Operation response;
    MESHAE_RETURN_IF_ERROR(CallWithRetry(
        retry, Idempotency::kNotIdempotent,
        [&] {
          return Unary(
              data.deadline, [&](grpc::ClientContext* ctx) { return stub_->Train(ctx, request, &response); },
              Idempotency::kNotIdempotent);
        },
        on_wait));
    return FromProto(response);
  }

  template <typename Method>
  absl::StatusOr<OperationData> OperationCall(const std::string& id, Method method) {
    pb::GetOperationRequest request;
    request.set_id(id);
    pb::Operation response;
    MESHAE_RETURN_IF_ERROR(Unary(options_.deadline, [&](grpc::ClientContext* ctx) {
      return ((*stub_).*method)(ctx, request, &response);
    }));
    return FromProto(response);
  }

  absl::StatusOr<OperationData> WatchOperation(const std::string& id,
                                               const std::function<void(const OperationData&)>& on_update,
                                               std::chrono::milliseconds deadline) {
    pb::GetOperationRequest request;
    request.set_id(id);
    std::optional<OperationData> last;
    // A watch that loses its connection after progress is re-opened: the server sends the current state first.
    for (int reopen = 0;; ++reopen) {
      bool progressed = false;
      absl::Status status = Stream<pb::Operation>(
          deadline, [&](grpc::ClientContext* ctx) { return stub_->WatchOperation(ctx, request); },
          [&](const pb::Operation& op) {
            progressed = true;
            last = FromProto(op);
            if (on_update) on_update(*last);
            return absl::OkStatus();
          });
      if (last && last->done) return *last;
      if (reopen >= 100) {
        return status.ok() ? absl::InternalError(absl::StrCat("operation ", id, ": the watch keeps ending early"))
                           : status;
      }
      if (!status.ok() && !(status.code() == absl::StatusCode::kUnavailable && progressed)) return status;
      if (!status.ok()) std::this_thread::sleep_for(Backoff(0));
      if (status.ok()) {
        // The stream ended without a done message: ask once more for the state.
        absl::StatusOr<OperationData> now = OperationCall(id, &pb::Meshae::Stub::GetOperation);
        if (!now.ok()) return now.status();
        if (now->done) {
          if (on_update) on_update(*now);
          return now;
        }
      }
    }
  }

  absl::StatusOr<std::vector<ModelInfoData>> ListModels() {
    pb::ListModelsRequest request;
    pb::ListModelsResponse response;
    MESHAE_RETURN_IF_ERROR(Unary(options_.deadline, [&](grpc::ClientContext* ctx) {
      return stub_->ListModels(ctx, request, &response);
    }));
    std::vector<ModelInfoData> out;
    for (const pb::ModelInfo& m : response.models()) out.push_back(FromProto(m));
    return out;
  }

  absl::StatusOr<ModelInfoData> GetModel(const std::string& name, int64_t version) {
    pb::ModelRef request;
    request.set_name(name);
    request.set_version(version);
    pb::ModelInfo response;
    MESHAE_RETURN_IF_ERROR(Unary(options_.deadline, [&](grpc::ClientContext* ctx) {
      return stub_->GetModel(ctx, request, &response);
    }));
    return FromProto(response);
  }

  absl::StatusOr<OperationData> GetOperation(const std::string& id) {
    return OperationCall(id, &pb::Meshae::Stub::GetOperation);
  }
  absl::StatusOr<OperationData> CancelOperation(const std::string& id) {
    return OperationCall(id, &pb::Meshae::Stub::CancelOperation);
  }

 private:
  ClientOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<pb::Meshae::Stub> stub_;
  grpc::GenericStub generic_;
  std::mutex rng_mu_;
  std::mt19937_64 rng_;
};

// ---- Client ---------------------------------------------------------------------------------------------------

absl::StatusOr<std::unique_ptr<Client>> Client::Create(const ClientOptions& options) {
  if (options.target.empty()) return absl::InvalidArgumentError("no server target (HOST:PORT)");
  if (options.max_message_bytes <= 0 || options.max_message_bytes > (int64_t{1} << 31) - 1) {
    return absl::InvalidArgumentError("max_message_bytes must be in 1 .. 2^31 - 1");
  }
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  if (options.tls) {
    grpc::SslCredentialsOptions ssl;
    constexpr int64_t kMaxPem = int64_t{16} << 20;
    if (!options.tls_ca_file.empty()) {
      MESHAE_ASSIGN_OR_RETURN(ssl.pem_root_certs, ReadFileToString(options.tls_ca_file, kMaxPem));
    }
    if (options.tls_cert_file.empty() != options.tls_key_file.empty()) {
      return absl::InvalidArgumentError("mutual TLS needs both a client certificate and its key");
    }
    if (!options.tls_cert_file.empty()) {
      MESHAE_ASSIGN_OR_RETURN(ssl.pem_cert_chain, ReadFileToString(options.tls_cert_file, kMaxPem));
      MESHAE_ASSIGN_OR_RETURN(ssl.pem_private_key, ReadFileToString(options.tls_key_file, kMaxPem));
    }
    credentials = grpc::SslCredentials(ssl);
  } else {
    if (!options.tls_ca_file.empty() || !options.tls_cert_file.empty() || !options.tls_key_file.empty()) {
      return absl::InvalidArgumentError("TLS files given without TLS (--tls)");
    }
    credentials = grpc::InsecureChannelCredentials();
  }
  grpc::ChannelArguments args;
  args.SetMaxSendMessageSize(static_cast<int>(options.max_message_bytes));
  args.SetMaxReceiveMessageSize(static_cast<int>(options.max_message_bytes));
  // Reconnect quickly so that our own retries (not the channel's backoff) decide how long UNAVAILABLE lasts.
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 100);
  args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 100);
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 2000);
  args.SetInt(GRPC_ARG_ENABLE_RETRIES, 0);  // retries are ours (Impl::Unary), counted by max_attempts
  std::shared_ptr<grpc::Channel> channel = grpc::CreateCustomChannel(options.target, credentials, args);
  if (!channel) return absl::InternalError(absl::StrCat("cannot create a channel to ", options.target));
  return std::unique_ptr<Client>(new Client(std::make_unique<Impl>(options, std::move(channel))));
}

Client::Client(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Client::~Client() = default;
const ClientOptions& Client::options() const { return impl_->options(); }

absl::StatusOr<bool> Client::Health(const std::string& service) { return impl_->Health(service); }

absl::StatusOr<EncodeResult> Client::Encode(const TriMesh& mesh, const std::string& model, int64_t version,
                                            const std::string& template_category) {
  return impl_->Encode(mesh, model, version, template_category);
}

absl::StatusOr<EncodeResult> Client::EncodeFile(const std::string& mesh_path, const std::string& model,
                                                int64_t version, const std::string& template_category) {
  MESHAE_ASSIGN_OR_RETURN(TriMesh mesh, ReadMesh(mesh_path));
  return impl_->Encode(mesh, model, version, template_category);
}

absl::StatusOr<DecodeResult> Client::Decode(const LatentCodeData& code, const std::string& template_category,
                                            const std::optional<Normalization>& denormalize, int position_bits) {
  return impl_->Decode(code, template_category, denormalize, position_bits);
}

absl::StatusOr<std::vector<DecodedItemData>> Client::Interpolate(
    const LatentInputData& a, const LatentInputData& b, const std::string& model, int steps, int64_t version,
    const std::string& template_category, bool codes_only,
    const std::function<void(const DecodedItemData&)>& on_item) {
  return impl_->Interpolate(a, b, model, steps, version, template_category, codes_only, on_item);
}

absl::StatusOr<std::vector<DecodedItemData>> Client::Combine(const std::vector<LatentInputData>& inputs,
                                                             const std::vector<std::vector<double>>& weights,
                                                             const std::string& model, int64_t version,
                                                             const std::string& template_category,
                                                             bool codes_only) {
  return impl_->Combine(inputs, weights, model, version, template_category, codes_only);
}

absl::StatusOr<MatchResultData> Client::Match(const TriMesh& source, const TriMesh& target, const std::string& model,
                                              int64_t version, bool include_fmap, const std::string& method) {
  return impl_->Match(source, target, model, version, include_fmap, method);
}

absl::StatusOr<OperationData> Client::Train(const TrainRequestData& request) {
  return impl_->Train(request, RetryOptions::Disabled(), nullptr);
}
absl::StatusOr<OperationData> Client::Train(const TrainRequestData& request, const RetryOptions& retry,
                                            const RetryObserver& on_wait) {
  return impl_->Train(request, retry, on_wait);
}
absl::StatusOr<OperationData> Client::GetOperation(const std::string& id) { return impl_->GetOperation(id); }
absl::StatusOr<OperationData> Client::WatchOperation(const std::string& id,
                                                     const std::function<void(const OperationData&)>& on_update,
                                                     std::chrono::milliseconds deadline) {
  return impl_->WatchOperation(id, on_update, deadline);
}
absl::StatusOr<OperationData> Client::CancelOperation(const std::string& id) { return impl_->CancelOperation(id); }
absl::StatusOr<std::vector<ModelInfoData>> Client::ListModels() { return impl_->ListModels(); }
absl::StatusOr<ModelInfoData> Client::GetModel(const std::string& name, int64_t version) {
  return impl_->GetModel(name, version);
}

}  // namespace meshae::client
