#include "core/model/linear_codec_model.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/fmap/latent_basis.h"
#include "core/fmap/map_conversion.h"

namespace meshae {

absl::StatusOr<LinearCodecModel> LinearCodecModel::Create(std::shared_ptr<const SavedBasis> basis,
                                                          CodecDetail detail) {
  if (basis == nullptr) return absl::InvalidArgumentError("no basis");
  MESHAE_RETURN_IF_ERROR(CheckSavedBasis(*basis));
  LinearCodecModel model;
  LinearCodecOptions options;
  options.k1 = basis->config.k1;
  options.k2 = basis->config.k2;
  options.detail = detail;
  for (const BasisTemplate& t : basis->templates) {
    // The codec works in the template's area-normalised frame, the one its operators describe.
    const Eigen::MatrixXd xyz = t.mesh.V;
    absl::StatusOr<LinearSpectralCodec> codec =
        LinearSpectralCodec::Create(t.operators.evecs, t.operators.mass, t.Ytilde, xyz, options);
    if (!codec.ok()) return Annotate(codec.status(), absl::StrCat("template of category '", t.category, "'"));
    model.codecs_.push_back(*std::move(codec));
  }
  model.basis_ = std::move(basis);
  model.detail_ = detail;
  return model;
}

absl::Status LinearCodecModel::CheckTemplate(int template_index) const {
  if (template_index < 0 || template_index >= num_templates()) {
    return absl::OutOfRangeError(
        absl::StrCat("template index ", template_index, " outside [0, ", num_templates(), ")"));
  }
  return absl::OkStatus();
}

absl::StatusOr<Eigen::MatrixXd> LinearCodecModel::ShapeBasis(int template_index, const MeshOperators& shape_ops,
                                                             const std::vector<int>& shape_to_template) const {
  return ShapeLatentBasis(*basis_, template_index, shape_ops, shape_to_template);
}

absl::StatusOr<Eigen::MatrixXd> ShapeLatentBasis(const SavedBasis& basis, int template_index,
                                                 const MeshOperators& shape_ops,
                                                 const std::vector<int>& shape_to_template) {
  if (template_index < 0 || template_index >= static_cast<int>(basis.templates.size())) {
    return absl::OutOfRangeError(
        absl::StrCat("template index ", template_index, " outside [0, ", basis.templates.size(), ")"));
  }
  const BasisTemplate& t = basis.templates[template_index];
  const int k1 = basis.config.k1;
  // The map template -> shape pulls back along shape_to_template (target = shape, source = template).
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd C_template_to_shape,
                          FunctionalMapFromPointMap(shape_to_template, t.operators.evecs, shape_ops.evecs,
                                                    shape_ops.mass, k1, k1));
  return ShapeBasisFromTemplate(C_template_to_shape, t.Ytilde);
}

absl::StatusOr<Eigen::MatrixXd> LinearCodecModel::Encode(const MeshOperators& shape_ops,
                                                         const Eigen::MatrixXd& Ytilde_s,
                                                         const VertexMatrix& normalized_xyz) const {
  if (normalized_xyz.rows() != shape_ops.num_vertices()) {
    return absl::InvalidArgumentError(absl::StrCat("shape has ", normalized_xyz.rows(), " vertices but its operators ",
                                                   shape_ops.num_vertices()));
  }
  // Encoding does not depend on the template: any codec of the model gives the same z.
  return codecs_.front().Encode(shape_ops.evecs, shape_ops.mass, Ytilde_s, Eigen::MatrixXd(normalized_xyz));
}

absl::StatusOr<VertexMatrix> LinearCodecModel::Decode(int template_index, const Eigen::MatrixXd& z) const {
  MESHAE_RETURN_IF_ERROR(CheckTemplate(template_index));
  if (!z.allFinite()) return absl::InvalidArgumentError("latent code has non-finite entries");
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd xyz, codecs_[template_index].Decode(z));
  return VertexMatrix(xyz);
}

absl::StatusOr<ReconstructionError> BoxNormalizedSquaredError(const VertexMatrix& reconstruction,
                                                              const VertexMatrix& truth, const BoundingBox& box,
                                                              BoxScaling scaling) {
  if (reconstruction.rows() != truth.rows() || reconstruction.rows() == 0) {
    return absl::InvalidArgumentError(absl::StrCat("reconstruction has ", reconstruction.rows(),
                                                   " vertices, truth ", truth.rows(), "; need equal and non-zero"));
  }
  if (!box.valid()) return absl::InvalidArgumentError("metric bounding box is empty");
  const VertexMatrix a = BoxNormalize(reconstruction, box, scaling),
                    b = BoxNormalize(truth, box, scaling);
  ReconstructionError error;
  error.vertices = reconstruction.rows();
  error.sum = (a - b).squaredNorm();
  error.per_vertex = error.sum / static_cast<double>(error.vertices);
  return error;
}

}  // namespace meshae
