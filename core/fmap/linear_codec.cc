#include "core/fmap/linear_codec.h"

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/common/quoted.h"
#include "core/fmap/spectral_pooling.h"

namespace meshae {

const char* CodecDetailName(CodecDetail detail) { return detail == CodecDetail::kTemplate ? "template" : "none"; }

absl::StatusOr<CodecDetail> ParseCodecDetail(std::string_view name) {
  if (name == CodecDetailName(CodecDetail::kNone)) return CodecDetail::kNone;
  if (name == CodecDetailName(CodecDetail::kTemplate)) return CodecDetail::kTemplate;
  return absl::InvalidArgumentError(
      absl::StrCat("decoder detail ", Quoted(name, 32, '\''), " is none of none, template"));
}

absl::StatusOr<LinearSpectralCodec> LinearSpectralCodec::Create(const Eigen::MatrixXd& template_basis,
                                                                const Eigen::VectorXd& template_mass,
                                                                const Eigen::MatrixXd& Ytilde_t,
                                                                const Eigen::MatrixXd& template_xyz,
                                                                const LinearCodecOptions& options) {
  if (options.k1 < 1 || options.k2 < 1 || options.k2 > options.k1) {
    return absl::InvalidArgumentError(absl::StrCat("need 1 <= k2 <= k1, got k1 = ", options.k1, ", k2 = ", options.k2));
  }
  if (Ytilde_t.rows() != options.k1 || Ytilde_t.cols() != options.k2) {
    return absl::InvalidArgumentError(absl::StrCat("Ytilde_t is ", Ytilde_t.rows(), " by ", Ytilde_t.cols(),
                                                   ", expected ", options.k1, " by ", options.k2));
  }
  if (template_xyz.cols() != 3) {
    return absl::InvalidArgumentError(absl::StrCat("template xyz has ", template_xyz.cols(), " columns, expected 3"));
  }
  LinearSpectralCodec codec;
  absl::StatusOr<Eigen::MatrixXd> z_t = SpectralPool(template_basis, template_mass, Ytilde_t, options.k1, template_xyz);
  if (!z_t.ok()) return z_t.status();
  codec.options_ = options;
  codec.basis_t_ = template_basis.leftCols(options.k1);
  codec.Ytilde_t_ = Ytilde_t;
  codec.xyz_t_ = template_xyz;
  codec.z_t_ = *std::move(z_t);
  return codec;
}

absl::StatusOr<Eigen::MatrixXd> LinearSpectralCodec::Encode(const Eigen::MatrixXd& basis, const Eigen::VectorXd& mass,
                                                            const Eigen::MatrixXd& Ytilde_s,
                                                            const Eigen::MatrixXd& xyz) const {
  if (Ytilde_s.rows() != options_.k1 || Ytilde_s.cols() != options_.k2) {
    return absl::InvalidArgumentError(absl::StrCat("Ytilde_s is ", Ytilde_s.rows(), " by ", Ytilde_s.cols(),
                                                   ", expected ", options_.k1, " by ", options_.k2));
  }
  if (xyz.cols() != 3) return absl::InvalidArgumentError(absl::StrCat("xyz has ", xyz.cols(), " columns, expected 3"));
  return SpectralPool(basis, mass, Ytilde_s, options_.k1, xyz);
}

absl::StatusOr<Eigen::MatrixXd> LinearSpectralCodec::Decode(const Eigen::MatrixXd& z) const {
  if (z.rows() != options_.k2 || z.cols() != 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("z is ", z.rows(), " by ", z.cols(), ", expected ", options_.k2, " by 3"));
  }
  if (options_.detail == CodecDetail::kTemplate) {
    const Eigen::MatrixXd delta = z - z_t_;
    return Eigen::MatrixXd(xyz_t_ + basis_t_ * (Ytilde_t_ * delta));
  }
  return SpectralUnpool(basis_t_, Ytilde_t_, options_.k1, z);
}

}  // namespace meshae
