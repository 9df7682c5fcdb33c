// Conversions between the meshae.v1 messages and core types (docs/design.md section 9: server/ is the only place
// that sees both). Everything that comes from a client is checked here and refused with InvalidArgument (or
// ResourceExhausted for caps) naming the field, before any core code runs on it; meshes go through the one ingest
// policy (core/mesh/mesh_ingest.h), training requests become the core's TrainingRequest, resolved by
// ResolveTraining like the lab's.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/fmap/axiomatic_matching.h"
#include "core/mesh/mesh_ingest.h"
#include "core/mesh/normalization.h"
#include "core/mesh/tri_mesh.h"
#include "core/service/latent_service.h"
#include "core/service/training_jobs.h"
#include "core/service/training_request.h"
#include "core/store/model_store.h"
#include "meshae/v1/meshae.pb.h"

namespace meshae::server {

// Limits applied to what clients send (from the server's flags).
struct ConvertOptions {
  MeshIngestPolicy ingest;  // the LatentService's own (main.cc sets both from one policy)
  int64_t max_code_entries = int64_t{1} << 20;
};

// A client's mesh through the ingest policy (empty, byte cap, Draco header, hardened decode, validation; once).
// Errors are prefixed with `what` (e.g. "mesh", "source").
absl::StatusOr<IngestedMesh> MeshFromProto(const meshae::v1::Mesh& mesh, const ConvertOptions& options,
                                           const std::string& what = "mesh");

// A model reference that names a model: a name and a version >= 0 (0: the newest).
absl::Status CheckModelRef(const meshae::v1::ModelRef& ref);

// draco.position_bits: 0 -> 14; otherwise 8..24, else InvalidArgument (wire/draco_wire.h).
absl::StatusOr<int> PositionBits(const meshae::v1::DracoOptions& draco);

// rows, cols > 0, rows * cols == values_size <= max_entries, every value finite.
absl::StatusOr<LatentCode> CodeFromProto(const meshae::v1::LatentCode& code, int64_t max_entries);
void CodeToProto(const LatentCode& code, meshae::v1::LatentCode* out);

void NormalizationToProto(const SimilarityTransform& transform, meshae::v1::Normalization* out);
// Finite centre, finite positive scale.
absl::StatusOr<SimilarityTransform> NormalizationFromProto(const meshae::v1::Normalization& normalization,
                                                           const std::string& what = "normalization");

void MatchQualityToProto(const MatchQuality& quality, meshae::v1::MatchQuality* out);
void TimingsToProto(const StageSeconds& seconds, double decode_input, double encode_output,
                    meshae::v1::StageTimings* out);

// TrainRequest -> the request ResolveTraining resolves. What the proto leaves at 0, "" or unset stays unset there
// (the dataset's defaults) or takes the options structs' defaults; kind "autoencoder" with autoencoder.pooling
// "global" is the global-pooling kind. InvalidArgument naming the field ("k1", "autoencoder.width") for negative
// numbers, non-finite values and unknown names; the ranges are ResolveTraining's. The dataset label and split are
// the caller's (they depend on where the data is).
absl::StatusOr<TrainingRequest> TrainingRequestFromProto(const meshae::v1::TrainRequest& request);

// A Train with resume_operation set: the id has an operation id's shape, and nothing else is asked for but
// (optionally) the model name: the operation's recorded request is what runs. InvalidArgument naming the field set.
absl::Status CheckResumeRequest(const meshae::v1::TrainRequest& request);

meshae::v1::Operation::State OperationStateToProto(OperationState state);
void OperationToProto(const OperationStatus& status, meshae::v1::Operation* out);

// `versions`: every served version of the model (ModelStore::Versions). The latent shape is the manifest config's
// latent_rows / latent_cols when it has them (what the codec produces), else k2 x 3 for a linear model.
// `arithmetic`: what this server serves the model in (ServedArithmetic), empty when it cannot.
void ModelInfoToProto(const StoredModel& model, const std::vector<int64_t>& versions, std::string_view arithmetic,
                      meshae::v1::ModelInfo* out);

}  // namespace meshae::server
