// The linear spectral codec (core/fmap/linear_codec.h) served from a SavedBasis: one codec per template, the
// shape basis Ytilde_s = C_ts Ytilde_t of a new shape from its point map to a template, and the paper's
// reconstruction metric. Coordinates: Encode takes an area-normalised shape (its operators were computed on it);
// Decode returns area-normalised coordinates on the template's vertices, which the caller maps back with the
// input's SimilarityTransform.
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/fmap/linear_codec.h"
#include "core/mesh/normalization.h"
#include "core/model/latent_codec.h"
#include "core/model/saved_basis.h"
#include "core/spectral/mesh_operators.h"

namespace meshae {

class LinearCodecModel : public LatentCodec {
 public:
  // InvalidArgument when the basis fails CheckSavedBasis.
  static absl::StatusOr<LinearCodecModel> Create(std::shared_ptr<const SavedBasis> basis, CodecDetail detail);

  const SavedBasis& basis() const override { return *basis_; }
  int code_rows() const override { return basis_->config.k2; }
  int code_cols() const override { return 3; }
  int num_templates() const { return static_cast<int>(codecs_.size()); }
  CodecDetail detail() const { return detail_; }

  // Ytilde_s = C_ts Ytilde_t, C_ts = Phi_s^T M_s Phi_t[shape_to_template, :] at size k1. `shape_to_template` has
  // length #V_s: the template vertex of every shape vertex (the pull-back T_st). OutOfRange for a bad template
  // index; InvalidArgument for a map of the wrong length or with entries outside the template.
  absl::StatusOr<Eigen::MatrixXd> ShapeBasis(int template_index, const MeshOperators& shape_ops,
                                             const std::vector<int>& shape_to_template) const;

  // z (k2 by 3) of an area-normalised shape with operators `shape_ops` and basis `Ytilde_s`.
  absl::StatusOr<Eigen::MatrixXd> Encode(const MeshOperators& shape_ops, const Eigen::MatrixXd& Ytilde_s,
                                         const VertexMatrix& normalized_xyz) const override;

  // Area-normalised xyz on template `template_index`'s vertices. OutOfRange for a bad index; InvalidArgument for
  // a z that is not k2 by 3 or not finite.
  absl::StatusOr<VertexMatrix> Decode(int template_index, const Eigen::MatrixXd& z) const override;
  std::string arithmetic() const override { return "double"; }

 private:
  LinearCodecModel() = default;
  absl::Status CheckTemplate(int template_index) const;

  std::shared_ptr<const SavedBasis> basis_;
  CodecDetail detail_ = CodecDetail::kNone;
  std::vector<LinearSpectralCodec> codecs_;
};

// The paper's reconstruction metric (docs/design.md section 2): both point sets mapped into [-1,1] with `box`
// (BoxNormalize, uniform scale unless told otherwise), then the squared distances summed over the rows (`sum`) and averaged (`per_vertex`).
struct ReconstructionError {
  double sum = 0;
  double per_vertex = 0;
  int64_t vertices = 0;
};
// InvalidArgument for different row counts, no rows, or an invalid box.
absl::StatusOr<ReconstructionError> BoxNormalizedSquaredError(const VertexMatrix& reconstruction,
                                                              const VertexMatrix& truth, const BoundingBox& box,
                                                              BoxScaling scaling = BoxScaling::kUniform);

}  // namespace meshae
