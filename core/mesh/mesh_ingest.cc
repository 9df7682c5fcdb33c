#include "core/mesh/mesh_ingest.h"

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/mesh/draco_codec.h"

namespace meshae {

absl::StatusOr<IngestedMesh> IngestDraco(std::string_view bytes, const MeshIngestPolicy& policy,
                                         const std::string& what) {
  if (bytes.empty()) return absl::InvalidArgumentError(absl::StrCat(what, " is empty"));
  DracoDecodeOptions draco;
  draco.max_bytes = policy.max_draco_bytes;
  draco.limits = policy.validation.inspect.limits;
  draco.validation = policy.validation;
  // DecodeDraco applies the byte cap, the header pre-check, the decoder's memory cap and the validation, in order.
  absl::StatusOr<TriMesh> decoded = DecodeDraco(bytes, draco);
  if (!decoded.ok()) return Annotate(decoded.status(), what);
  return IngestedMesh(*std::move(decoded));
}

absl::StatusOr<IngestedMesh> IngestMesh(TriMesh mesh, const MeshIngestPolicy& policy, const std::string& what) {
  MESHAE_RETURN_IF_ERROR(Annotate(ValidateMesh(mesh, policy.validation), what));
  return IngestedMesh(std::move(mesh));
}

}  // namespace meshae
