// Structural and numerical checks of a TriMesh, run after every read (file or Draco). InspectMesh reports every
// problem with the index it concerns; ValidateMesh turns a report into an error according to a policy, so each
// caller decides what it can tolerate. Out-of-range indices, non-finite coordinates, empty meshes and size caps
// are always fatal: nothing downstream can work on them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/mesh/tri_mesh.h"

namespace meshae {

struct MeshLimits {
  int64_t max_vertices = 2'000'000;
  int64_t max_faces = 4'000'000;
};

enum class MeshIssueKind {
  kEmptyMesh,            // no vertices or no faces (always fatal)
  kTooManyVertices,      // over MeshLimits::max_vertices (always fatal)
  kTooManyFaces,         // over MeshLimits::max_faces (always fatal)
  kNonFiniteCoordinate,  // NaN or Inf in V; index = vertex (always fatal)
  kIndexOutOfRange,      // face refers to a vertex outside [0, #V); index = face (always fatal)
  kDegenerateFace,       // zero area or a repeated vertex; index = face
  kDuplicateFace,        // same vertex set as an earlier face; index = face
  kUnreferencedVertex,   // in no face; index = vertex
  kNonManifoldEdge,      // edge in more than two faces; index = a face on it
  kNonManifoldVertex,    // faces around the vertex form more than one fan; index = vertex
};
constexpr int kNumMeshIssueKinds = 10;

const char* MeshIssueKindName(MeshIssueKind kind);  // "degenerate_face", ...
bool IsAlwaysFatal(MeshIssueKind kind);

struct MeshIssue {
  MeshIssueKind kind;
  int64_t index = -1;  // vertex or face index, -1 when the issue concerns the whole mesh
  std::string detail;  // human-readable, names the values involved
};

struct InspectOptions {
  MeshLimits limits;
  // A face is degenerate when its area is at most this fraction of the squared mean edge length of the mesh.
  double degenerate_area_ratio = 1e-12;
  // Issues listed per kind (all are counted); keeps reports of hostile meshes small.
  int max_listed_per_kind = 16;
};

struct MeshReport {
  int64_t num_vertices = 0;
  int64_t num_faces = 0;
  int num_components = 0;      // connected components of the face graph (referenced vertices only)
  int64_t num_boundary_edges = 0;
  int64_t counts[kNumMeshIssueKinds] = {};  // every issue, by kind
  std::vector<MeshIssue> issues;            // the first max_listed_per_kind of each kind
  // Topology (components, manifoldness, duplicates) is only analysed when indices are in range.
  bool topology_checked = false;

  int64_t count(MeshIssueKind kind) const { return counts[static_cast<int>(kind)]; }
  bool clean() const;  // no issue of any kind
};

MeshReport InspectMesh(const TriMesh& mesh, const InspectOptions& options = {});

// Which of the tolerable issues a caller refuses. The always-fatal kinds are refused regardless.
struct ValidationPolicy {
  InspectOptions inspect;
  bool allow_degenerate_faces = true;
  bool allow_duplicate_faces = true;
  bool allow_unreferenced_vertices = true;
  bool allow_non_manifold = true;
  bool allow_multiple_components = true;

  // Everything but the always-fatal kinds is tolerated (the default after reading a file).
  static ValidationPolicy Lenient() { return ValidationPolicy{}; }
  // Only clean, single-component, manifold meshes.
  static ValidationPolicy Strict();
};

// InvalidArgument naming the first refused issues (kind, index, values) or ResourceExhausted for size caps;
// OK otherwise. `report` receives the full report when not null.
absl::Status ValidateMesh(const TriMesh& mesh, const ValidationPolicy& policy = {},
                          MeshReport* report = nullptr);

std::string FormatReport(const MeshReport& report);  // multi-line summary for humans

}  // namespace meshae
