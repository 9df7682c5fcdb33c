// Everything spectral that meshae computes once per mesh (docs/design.md sections 2 and 6): the cotangent Laplacian,
// lumped mass, eigenbasis, tangent frames and gradient operators. One eigensolve with
// k = max(k_eig, k1, zoomout_max) serves DiffusionNet, functional maps and spectral pooling, so callers ask for
// the largest k they need. All in double; LibTorch code converts to float once per mesh.
//
// The mesh is used as given: callers area-normalise first (core/mesh/normalization.h), as the pipeline requires.
#pragma once

#include <string>
#include <string_view>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/common/content_hash.h"
#include "core/mesh/tri_mesh.h"
#include "core/spectral/eigensolver.h"
#include "core/spectral/gradient.h"
#include "core/spectral/laplacian.h"
#include "core/spectral/tangent_frames.h"

namespace meshae {

struct MeshOperatorOptions {
  int k_eig = 128;
  EigensolverOptions eigensolver;  // its k is overridden by k_eig
  GradientOptions gradient;
  bool compute_gradients = true;   // frames + gradX/gradY (DiffusionNet); not needed for plain matching
};

struct MeshOperators {
  Eigen::VectorXd mass;     // #V, lumped mass diagonal
  SparseMatrixD L;          // #V by #V
  Eigen::VectorXd evals;    // k_eig, ascending
  Eigen::MatrixXd evecs;    // #V by k_eig, M-orthonormal
  TangentFrames frames;     // empty when compute_gradients is false
  SparseMatrixD grad_x, grad_y;

  int64_t num_vertices() const { return mass.size(); }
  int k() const { return static_cast<int>(evals.size()); }
  size_t ApproximateBytes() const;
};

struct MeshOperatorTimings {
  double laplacian = 0;
  double eigensolve = 0;
  double operators = 0;  // frames + gradients
};

absl::StatusOr<MeshOperators> ComputeMeshOperators(const TriMesh& mesh, const MeshOperatorOptions& options = {},
                                                   MeshOperatorTimings* timings = nullptr);

// Content hash of (V, F, every option that changes the result): the operator cache key.
ContentHash MeshOperatorKey(const TriMesh& mesh, const MeshOperatorOptions& options);

// Binary form for the on-disk cache and the model store. The mesh is stored alongside so that a cache hit can
// be verified against the mesh it claims to describe.
std::string SerializeMeshOperators(const TriMesh& mesh, const MeshOperators& ops);
// DataLoss for corrupt, truncated or foreign bytes; the decoded mesh is returned in `mesh` when not null.
absl::StatusOr<MeshOperators> DeserializeMeshOperators(std::string_view bytes, TriMesh* mesh = nullptr);

}  // namespace meshae
