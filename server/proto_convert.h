// Conversions between the meshae.v1 messages and core types (DESIGN.md section 9: server/ is the only place that
// sees both). Everything that comes from a client is checked here and refused with InvalidArgument (or
// ResourceExhausted for caps) naming the field, before any core code runs on it.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/fmap/axiomatic_matching.h"
#include "core/mesh/normalization.h"
#include "core/mesh/tri_mesh.h"
#include "core/mesh/validation.h"
#include "core/service/latent_service.h"
#include "core/service/training_jobs.h"
#include "core/store/model_store.h"
#include "meshae/v1/meshae.pb.h"

namespace meshae::server {

// Limits applied to what clients send (from the server's flags).
struct ConvertOptions {
  int64_t max_draco_bytes = int64_t{64} << 20;
  MeshLimits limits;
  int64_t max_code_entries = int64_t{1} << 20;
};

constexpr int kDefaultPositionBits = 14;
constexpr int kMinPositionBits = 8;
// Draco 1.5.5's encoder allocates about 4 bytes per grid step (2^bits), whatever the mesh: cap what clients ask.
constexpr int kMaxPositionBits = 24;

// Draco bytes -> mesh: empty -> InvalidArgument "<what> is empty"; the header pre-check, then the hardened
// decoder with the byte and vertex/face caps. Errors are prefixed with `what` (e.g. "mesh", "source").
absl::StatusOr<TriMesh> MeshFromProto(const meshae::v1::Mesh& mesh, const ConvertOptions& options,
                                      const std::string& what = "mesh");

// 0 -> 14; otherwise 8..24, else InvalidArgument.
absl::StatusOr<int> PositionBits(const meshae::v1::DracoOptions& draco);
// Mesh -> Draco bytes, vertex and face order kept (Draco's sequential method), so that vertex i of a decoded
// mesh is vertex i of its template.
absl::StatusOr<std::string> MeshToDraco(const TriMesh& mesh, int position_bits);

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

// TrainRequest.autoencoder -> the network and its training options, over the defaults of DESIGN.md section 7:
// 0 (or unset) is the default of every number, an empty pooling is "spectral"; the distance-loss weight, when
// unset, is 0 with ground-truth maps and 10 otherwise. InvalidArgument naming the field ("autoencoder.width")
// for negative numbers, non-finite values or an unknown pooling; the upper bounds are TrainingJobs::Start's.
struct AutoencoderTrainSettings {
  AutoencoderConfig config;
  AutoencoderTrainingOptions training;
};
absl::StatusOr<AutoencoderTrainSettings> AutoencoderSettingsFromProto(const meshae::v1::AutoencoderOptions& options,
                                                                      bool ground_truth_maps);

meshae::v1::Operation::State OperationStateToProto(OperationState state);
void OperationToProto(const OperationStatus& status, meshae::v1::Operation* out);

// `versions`: every served version of the model (ModelStore::Versions). The latent shape is the manifest config's
// latent_rows / latent_cols when it has them (what the codec produces), else k2 x 3 for a linear model.
// `arithmetic`: what this server serves the model in (ServedArithmetic), empty when it cannot.
void ModelInfoToProto(const StoredModel& model, const std::vector<int64_t>& versions, std::string_view arithmetic,
                      meshae::v1::ModelInfo* out);

}  // namespace meshae::server
