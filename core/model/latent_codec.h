// What serving needs of a model of any kind: encode an area-normalised shape (its operators, its latent basis
// Ytilde_s = C_ts Ytilde_t and its coordinates) to a code, and decode a code onto one of the model's templates
// (area-normalised coordinates on the template's vertices). The linear codec (linear_codec_model.h) and the
// learned autoencoder (autoencoder_model.h) implement it; the service never needs to know which it holds.
// Implementations are immutable after construction and safe to call from several threads.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/mesh/tri_mesh.h"
#include "core/model/saved_basis.h"
#include "core/spectral/mesh_operators.h"

namespace meshae {

class LatentCodec {
 public:
  virtual ~LatentCodec() = default;

  virtual const SavedBasis& basis() const = 0;
  // The code's shape: rows by cols (k2 by 3 for the linear codec, k2 by F or 1 by F for the autoencoder).
  virtual int code_rows() const = 0;
  virtual int code_cols() const = 0;

  // The eigenpairs a learned encoder runs DiffusionNet with (the input then also needs gradient operators);
  // 0 for an encoder that only pools (the linear codec).
  virtual int encoder_k_eig() const { return 0; }

  // The arithmetic Encode and Decode run in, for reports and ListModels: "double" (the linear codec) or the
  // precision of a network's products ("float32", "bfloat16").
  virtual std::string arithmetic() const = 0;

  // InvalidArgument for coordinates whose row count differs from the operators' or a basis of the wrong shape.
  virtual absl::StatusOr<Eigen::MatrixXd> Encode(const MeshOperators& shape_ops, const Eigen::MatrixXd& Ytilde_s,
                                                 const VertexMatrix& normalized_xyz) const = 0;
  // OutOfRange for a bad template index; InvalidArgument for a code of the wrong shape or not finite.
  virtual absl::StatusOr<VertexMatrix> Decode(int template_index, const Eigen::MatrixXd& z) const = 0;
};

// Ytilde_s = C_ts Ytilde_t, C_ts = Phi_s^T M_s Phi_t[shape_to_template, :] at size k1, for a shape with operators
// `shape_ops` and its point map to template `template_index` (`shape_to_template`: the template vertex of every
// shape vertex). OutOfRange for a bad template index; InvalidArgument for a map of the wrong length or with
// entries outside the template.
absl::StatusOr<Eigen::MatrixXd> ShapeLatentBasis(const SavedBasis& basis, int template_index,
                                                 const MeshOperators& shape_ops,
                                                 const std::vector<int>& shape_to_template);

}  // namespace meshae
