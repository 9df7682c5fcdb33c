// The one policy for a mesh that arrives from outside (an RPC's Draco bytes, an uploaded training shape, a mesh a
// library caller hands to LatentService): the byte cap, the Draco header pre-check, the hardened decode and the
// validation, each run once (docs/design.md section 9). An IngestedMesh is the proof that it ran: only the two
// functions below make one, and code that takes an IngestedMesh checks nothing again.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>

#include "absl/status/statusor.h"
#include "core/mesh/tri_mesh.h"
#include "core/mesh/validation.h"

namespace meshae {

struct MeshIngestPolicy {
  int64_t max_draco_bytes = int64_t{64} << 20;  // a Draco buffer over this is ResourceExhausted before decoding
  ValidationPolicy validation;                  // its inspect.limits cap vertices and faces
};

class IngestedMesh;

// Draco bytes: InvalidArgument "<what> is empty" for none; ResourceExhausted over the byte cap or the vertex/face
// caps; InvalidArgument for a bad header, a failed decode or a mesh the validation refuses. Errors start with
// `what` (e.g. "mesh", "source", "shapes[3] 'a'").
absl::StatusOr<IngestedMesh> IngestDraco(std::string_view bytes, const MeshIngestPolicy& policy,
                                         const std::string& what = "mesh");
// A mesh already in memory: the validation alone, with the same errors.
absl::StatusOr<IngestedMesh> IngestMesh(TriMesh mesh, const MeshIngestPolicy& policy, const std::string& what = "mesh");

class IngestedMesh {
 public:
  const TriMesh& mesh() const { return mesh_; }
  int64_t num_vertices() const { return mesh_.num_vertices(); }

 private:
  friend absl::StatusOr<IngestedMesh> IngestDraco(std::string_view, const MeshIngestPolicy&, const std::string&);
  friend absl::StatusOr<IngestedMesh> IngestMesh(TriMesh, const MeshIngestPolicy&, const std::string&);
  explicit IngestedMesh(TriMesh mesh) : mesh_(std::move(mesh)) {}
  TriMesh mesh_;
};

}  // namespace meshae
