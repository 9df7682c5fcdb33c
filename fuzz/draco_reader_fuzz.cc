// Fuzz target: Draco streams as a mesh from outside arrives (an RPC's bytes, an uploaded training shape): IngestDraco
// with the default policy (core/mesh/mesh_ingest.h), which runs the byte cap, PrecheckDracoHeader, the guarded decode
// and the validation of core/mesh/draco_codec.h. Draco itself is the uninstrumented system library, so coverage
// guides the fuzzer through meshae's checks only; a crash inside Draco is still caught (its allocations go through
// ASan). Then the promises around an accepted stream: the pre-check alone accepts it too, and the mesh re-encoded
// the way the wire does (sequential, 14 bits), unless EncodeDraco refuses it, decodes again with the same counts.
#include <cstddef>
#include <cstdint>

#include "absl/strings/str_cat.h"
#include "core/mesh/draco_codec.h"
#include "core/mesh/mesh_ingest.h"
#include "fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  meshae::fuzz::QuietLogs();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using meshae::fuzz::FuzzCheck;
  const std::string_view bytes = meshae::fuzz::AsBytes(data, size);
  const absl::StatusOr<meshae::IngestedMesh> ingested = meshae::IngestDraco(bytes, meshae::MeshIngestPolicy{});
  if (!ingested.ok()) return 0;
  const meshae::TriMesh& mesh = ingested->mesh();
  const absl::Status precheck = meshae::PrecheckDracoHeader(bytes);
  FuzzCheck(precheck.ok(), absl::StrCat("an ingested stream fails the pre-check alone: ", precheck.ToString()));

  meshae::DracoEncodeOptions wire;
  wire.compression_level = 0;  // sequential: keeps vertices and faces in order
  const absl::StatusOr<std::string> encoded = meshae::EncodeDraco(mesh, wire);
  // EncodeDraco refuses some meshes the decoder accepts (coordinates beyond a quarter of float's range), as
  // InvalidArgument; any other error is Draco failing on a mesh meshae handed it.
  if (absl::IsInvalidArgument(encoded.status())) return 0;
  FuzzCheck(encoded.ok(), absl::StrCat("an ingested mesh cannot be encoded: ", encoded.status().ToString()));
  const absl::StatusOr<meshae::TriMesh> again = meshae::DecodeDraco(*encoded);
  FuzzCheck(again.ok(), absl::StrCat("a re-encoded ingested mesh does not decode: ", again.status().ToString()));
  FuzzCheck(again->num_vertices() == mesh.num_vertices() && again->num_faces() == mesh.num_faces(),
            "a sequential re-encoding changed the vertex or face count");
  return 0;
}
