// meshae::client::Client: the C++ client of the meshae.v1 service (proto/meshae/v1/meshae.proto), with plain C++
// types in and out, all in namespace meshae::client (core/service has types of the same names, such as
// EncodeResult, in namespace meshae). No protobuf or gRPC type appears in this header (the implementation is behind
// a pimpl).
//
// Every call
//   - sets a deadline (ClientOptions::deadline; Train and WatchOperation take their own),
//   - sends "authorization: Bearer <token>" when ClientOptions::token is set,
//   - retries UNAVAILABLE with exponential backoff and jitter, up to max_attempts attempts in all (a stream is
//     retried only while no message has arrived from it; Train only when the UNAVAILABLE proves the request never
//     reached the server, client/retry_policy.h), and the server's busy refusal (RESOURCE_EXHAUSTED "server busy:
//     ...", never a size cap) only when busy_retries > 0,
//   - returns the server's gRPC status as an absl::Status with the same code and message (wire/status_convert.h).
//
// Meshes are uploaded with the wire's Draco options (wire/draco_wire.h): Draco's sequential method, which keeps the
// vertex and face order of the caller's mesh, so that a vertex map returned by Match (target_to_source) refers to
// the caller's files (edgebreaker would reorder the vertices). Positions are quantised
// (ClientOptions::upload_position_bits, default 14 like Draco's own and the server's).
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/retry_policy.h"
#include "core/mesh/tri_mesh.h"

namespace meshae::client {

struct ClientOptions {
  std::string target;          // HOST:PORT (any gRPC target string)
  std::string token;           // bearer token; empty: no authorization header
  bool tls = false;
  std::string tls_ca_file;     // PEM roots; empty: the system's roots
  std::string tls_cert_file;   // client certificate (mutual TLS), with tls_key_file
  std::string tls_key_file;
  std::chrono::milliseconds deadline{60000};  // per call (per attempt)
  int max_attempts = 4;                       // 1: no retry
  std::chrono::milliseconds initial_backoff{200};  // doubled per retry (x0.5..1.5 jitter), at most 10 s
  int64_t max_message_bytes = int64_t{64} << 20;   // send and receive; larger uploads are refused client-side
  int upload_position_bits = 14;                   // Draco quantisation of uploads (wire::kDefaultPositionBits)
  // Unary calls refused because the server's queue is full (IsServerBusy: RESOURCE_EXHAUSTED with the server's
  // busy message; a cap's RESOURCE_EXHAUSTED never is) are retried this many times, after short waits. 0 (default):
  // the refusal is returned, for callers that schedule their own retries (RunBatch, Train with RetryOptions).
  int busy_retries = 0;
};

// What area normalisation removed: normalised = (x - center) * scale.
struct Normalization {
  double center[3] = {0, 0, 0};
  double scale = 1;
};

// A latent code (rows k2 by cols F, row-major values) tagged with the model that produced it. Stored as CODE.json:
//   {"format": "meshae-code", "format_version": 1, "model": "...", "model_version": 3, "rows": 45, "cols": 3,
//    "values": [...], "template_category": "...", "normalization": {"center": [x, y, z], "scale": s}}
// template_category and normalization are optional (what Encode reported).
struct LatentCodeData {
  std::string model;
  int64_t model_version = 0;
  int rows = 0;
  int cols = 0;
  std::vector<float> values;
};

struct CodeFile {
  LatentCodeData code;
  std::string template_category;              // empty when absent
  std::optional<Normalization> normalization;
};

// InvalidArgument naming the problem for rows * cols != values.size(), non-positive shape or non-finite values.
absl::Status ValidateLatentCode(const LatentCodeData& code);
// JSON text of a CODE.json (validates first).
absl::StatusOr<std::string> CodeFileToJson(const CodeFile& file);
// Parses a CODE.json text: InvalidArgument naming the key for a wrong format, missing or mistyped fields,
// rows * cols != number of values, non-finite values or normalisation.
absl::StatusOr<CodeFile> CodeFileFromJson(const std::string& text);
absl::StatusOr<CodeFile> ReadCodeFile(const std::string& path);
absl::Status WriteCodeFile(const std::string& path, const CodeFile& file);  // atomic (temp file + rename)

struct MatchQualityData {
  double descriptor_residual = 0;
  double orientation_residual = 0;
  double orthogonality_error = 0;
  double score = 0;
};

struct StageTimingsData {
  double decode_input = 0;
  double operators = 0;
  double match = 0;
  double model = 0;
  double encode_output = 0;
  double total = 0;
  bool operators_cached = false;
};

struct EncodeResult {
  LatentCodeData code;
  std::string template_category;
  Normalization normalization;
  MatchQualityData quality;
  StageTimingsData timings;
  int64_t vertices = 0;
};

struct DecodeResult {
  TriMesh mesh;
  std::string template_category;
};

// One item of Interpolate / Combine: t is the position on the line (Interpolate; 0 for Combine).
struct DecodedItemData {
  int index = 0;
  double t = 0;
  LatentCodeData code;
  TriMesh mesh;  // empty when codes_only
  std::string template_category;
};

// A mesh or a code (Interpolate and Combine inputs).
struct LatentInputData {
  std::optional<TriMesh> mesh;
  std::optional<LatentCodeData> code;
  static LatentInputData FromMesh(TriMesh m) { LatentInputData i; i.mesh = std::move(m); return i; }
  static LatentInputData FromCode(LatentCodeData c) { LatentInputData i; i.code = std::move(c); return i; }
};

struct MatchResultData {
  std::vector<int> target_to_source;  // source vertex of each target vertex, 0-based
  int fmap_rows = 0;
  int fmap_cols = 0;
  std::vector<float> C_source_to_target;  // row-major; empty unless include_fmap
  MatchQualityData quality;
  std::string method;  // "axiomatic" or "learned"
  double seconds = 0;  // the server's total
};

struct OperationData {
  std::string id;
  std::string state;  // "PENDING", "RUNNING", "SUCCEEDED", "FAILED", "CANCELLED", "STATE_UNSPECIFIED"
  bool done = false;
  std::string stage;
  int64_t step = 0;
  int64_t total_steps = 0;
  int epoch = 0;            // from stage "training" (autoencoder) on: the epoch in progress of `epochs`; else 0
  int epochs = 0;
  double loss = 0;          // from stage "training" on: the epoch's running mean loss; -1 (or 0) when none
  double eta_seconds = -1;  // -1: unknown
  double elapsed_seconds = 0;
  int error_code = 0;       // google.rpc.Code when FAILED
  std::string error_message;
  std::string result_model;  // the published version when SUCCEEDED
  int64_t result_version = 0;
  std::string model_name;
  std::string created_utc;
};

struct TemplateInfoData {
  std::string category;
  std::string shape_name;
  int64_t vertices = 0;
  int64_t faces = 0;
};

struct ModelInfoData {
  std::string name;
  int64_t version = 0;
  std::vector<int64_t> versions;
  std::string kind;
  int latent_rows = 0;
  int latent_cols = 0;
  std::vector<TemplateInfoData> templates;
  std::string config_json;
  std::string training_json;
  std::string metrics_json;
  std::string created_utc;
  std::string arithmetic;  // "double" | "float32" | "bfloat16": what the server serves it in
};

// TrainRequest.autoencoder: 0 / empty / unset is the server's default (docs/design.md section 7).
struct AutoencoderOptionsData {
  std::string pooling;  // "" | "spectral" | "global"
  int latent_features = 0;
  int width = 0;
  int blocks = 0;
  int epochs = 0;
  double learning_rate = 0;
  int lr_step_epochs = 0;
  double lr_gamma = 0;
  std::optional<double> distance_loss_weight;  // unset: 0 with ground-truth maps, 10 otherwise
  std::string distance_loss_form;  // "" (the server's: squared) | "squared" | "euclidean"
  std::string loss_reduction;      // "" (the server's: mean) | "mean" | "sum"
  uint64_t seed = 0;
  bool dropout = false;
  double dropout_probability = 0;    // 0: the server's default (0.5)
  std::string augment_rotation_axis;  // "" (off) | "x" | "y" | "z"
  double augment_scale = 0;           // 0: off
  double weight_average_decay = 0;    // 0: off
  bool xyz_in_code = false;           // the code's last 3 features are the input's xyz (the linear codec's code)
  std::string matmul_precision;       // "" or "float32" (default) | "bfloat16": the training job's products
  int k_eig = 0;
  bool any_set() const {
    return !pooling.empty() || latent_features != 0 || width != 0 || blocks != 0 || epochs != 0 ||
           learning_rate != 0 || lr_step_epochs != 0 || lr_gamma != 0 || distance_loss_weight.has_value() ||
           !distance_loss_form.empty() || !loss_reduction.empty() ||
           seed != 0 || dropout || dropout_probability != 0 || !augment_rotation_axis.empty() || augment_scale != 0 ||
           weight_average_decay != 0 || !matmul_precision.empty() || k_eig != 0 || xyz_in_code;
  }
};

// TrainRequest.matcher (kind "matcher"): 0 is the server's default (docs/design.md section 8).
struct MatcherOptionsData {
  int k = 0;
  int width = 0;
  int blocks = 0;
  int features = 0;
  int epochs = 0;
  int shapes_per_step = 0;
  double learning_rate = 0;
  double coupling_weight = 0;
  uint64_t seed = 0;
  bool any_set() const {
    return k || width || blocks || features || epochs || shapes_per_step || learning_rate || coupling_weight || seed;
  }
};

struct TrainRequestData {
  std::string name;
  // Exactly one of: a dataset NAME under the server's --data-root, or a local dataset directory (read with
  // LoadDataset and uploaded: every shape as Draco, .vts correspondence rows when the dataset has them, each
  // category's template flagged, the default split's test shapes held out).
  std::string server_dataset;
  std::string local_dataset_dir;
  std::string kind;    // "" = server default ("linear") | "linear" | "autoencoder"
  std::string maps;    // "" | "gt" | "axiomatic" | "learned"
  // maps "learned": the server's matcher model whose maps build the basis; empty: the job trains one first (with
  // `matcher`)
  std::string matcher_model;
  int k1 = 0;          // 0: server default
  int k2 = 0;
  std::string split;   // server datasets: split name; uploads: which split's test list to hold out ("" = default)
  std::string detail;  // "" | "none" | "template"
  AutoencoderOptionsData autoencoder;  // sent only when some field is set (kind "autoencoder")
  MatcherOptionsData matcher;  // sent only when some field is set (kind "matcher", or maps "learned" without a model)
  std::chrono::milliseconds deadline{300000};  // the Train call itself (the upload can be large)
  // Set: continue this INTERRUPTED operation from its last checkpoint (its own request is resumed; no dataset
  // and no other setting may be given, `name` may be empty).
  std::string resume_operation;
};

class Client {
 public:
  // Creates the channel (does not connect yet). InvalidArgument for an empty target; NotFound / InvalidArgument
  // for unreadable TLS files.
  static absl::StatusOr<std::unique_ptr<Client>> Create(const ClientOptions& options);
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  const ClientOptions& options() const;

  // grpc.health.v1.Health/Check: true when SERVING. Service "": the whole server, every model included;
  // "meshae.v1.Meshae": whether it takes calls; "meshae.v1.Meshae/<model>": one model. NotFound for a name the
  // server does not know.
  absl::StatusOr<bool> Health(const std::string& service = "");

  // version 0: the newest. template_category empty: the best matching template.
  absl::StatusOr<EncodeResult> Encode(const TriMesh& mesh, const std::string& model, int64_t version = 0,
                                      const std::string& template_category = "");
  absl::StatusOr<EncodeResult> EncodeFile(const std::string& mesh_path, const std::string& model,
                                          int64_t version = 0, const std::string& template_category = "");

  // position_bits 0: the server's default.
  absl::StatusOr<DecodeResult> Decode(const LatentCodeData& code, const std::string& template_category = "",
                                      const std::optional<Normalization>& denormalize = std::nullopt,
                                      int position_bits = 0);

  // steps >= 2 items, t = 0..1, in order. on_item (optional) sees each item as it arrives.
  absl::StatusOr<std::vector<DecodedItemData>> Interpolate(
      const LatentInputData& a, const LatentInputData& b, const std::string& model, int steps,
      int64_t version = 0, const std::string& template_category = "", bool codes_only = false,
      const std::function<void(const DecodedItemData&)>& on_item = nullptr);

  // One item per combination: sum_i weights[c][i] * z_i.
  absl::StatusOr<std::vector<DecodedItemData>> Combine(const std::vector<LatentInputData>& inputs,
                                                       const std::vector<std::vector<double>>& weights,
                                                       const std::string& model, int64_t version = 0,
                                                       const std::string& template_category = "",
                                                       bool codes_only = false);

  // model empty: axiomatic matching; a model with a learned matcher: its learned maps. `method`: "" (that choice),
  // "axiomatic" or "learned" (the server refuses it for a model without a matcher).
  absl::StatusOr<MatchResultData> Match(const TriMesh& source, const TriMesh& target, const std::string& model = "",
                                        int64_t version = 0, bool include_fmap = false,
                                        const std::string& method = "");

  absl::StatusOr<OperationData> Train(const TrainRequestData& request);
  // Train, sent again after a wait (`retry`: backoff and time budget) while the answer proves that no job was
  // started: the server's busy refusal (its Train pool or its training queue full), a connection that was never
  // made, a server shutting down (RetryReasonOf with Idempotency::kNotIdempotent). Any other answer is returned at
  // once: a Train the server may have accepted is never sent twice. The request (an upload included) is built
  // once. on_wait (optional) is told of each wait before it starts.
  absl::StatusOr<OperationData> Train(const TrainRequestData& request, const RetryOptions& retry,
                                      const RetryObserver& on_wait = nullptr);
  absl::StatusOr<OperationData> GetOperation(const std::string& id);
  // Calls on_update for every message until the operation is done; returns the last one. The stream has no
  // deadline unless `deadline` is positive. A lost connection before any message is retried; after one, the
  // watch is re-opened (the server's first message is the current state, so nothing is missed that matters).
  absl::StatusOr<OperationData> WatchOperation(const std::string& id,
                                               const std::function<void(const OperationData&)>& on_update,
                                               std::chrono::milliseconds deadline = std::chrono::milliseconds(0));
  absl::StatusOr<OperationData> CancelOperation(const std::string& id);

  absl::StatusOr<std::vector<ModelInfoData>> ListModels();
  absl::StatusOr<ModelInfoData> GetModel(const std::string& name, int64_t version = 0);

  class Impl;

 private:
  explicit Client(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The inputs of a batch: a directory (every file in it, not recursive, whose extension ReadMesh supports, sorted
// by name) or a text file with one path per line (blank lines and lines starting with '#' skipped, surrounding
// whitespace trimmed; paths are used as written, relative ones from the current directory). NotFound for a missing path;
// InvalidArgument for an empty result.
absl::StatusOr<std::vector<std::string>> ListBatchInputs(const std::string& dir_or_list);

// The name of a gRPC status code as grpc and absl spell it ("UNAVAILABLE", "INVALID_ARGUMENT", ...).
std::string StatusCodeName(absl::StatusCode code);

}  // namespace meshae::client
