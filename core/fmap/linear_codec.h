// The linear spectral codec (docs/design.md section 5): spectral pooling / unpooling applied to xyz itself, no network.
// Encode: z = pinv(Ytilde_s) Phi_s[:, :k1]^+ X_s (k2 by 3). Decode onto the template t:
//   detail kNone:     X = Phi_t[:, :k1] Ytilde_t z
//   detail kTemplate: X = X_t + Phi_t[:, :k1] Ytilde_t (z - z_t), z_t the template's own code, so the template's
//                     detail above the latent band is kept and Decode(z_t) = X_t exactly.
#pragma once

#include <string_view>

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace meshae {

enum class CodecDetail { kNone, kTemplate };
const char* CodecDetailName(CodecDetail detail);  // "none", "template"
// InvalidArgument naming the choices (quoting at most 32 characters of `name`).
absl::StatusOr<CodecDetail> ParseCodecDetail(std::string_view name);

struct LinearCodecOptions {
  int k1 = 48;
  int k2 = 45;  // <= k1
  CodecDetail detail = CodecDetail::kNone;
};

class LinearSpectralCodec {
 public:
  // `template_basis` #V_t by >= k1 (M-orthonormal), `template_mass` #V_t, `Ytilde_t` k1 by k2, `template_xyz`
  // #V_t by 3. Keeps basis[:, :k1], Ytilde_t, xyz and z_t. InvalidArgument for sizes that do not chain;
  // FailedPrecondition for a zero Ytilde_t.
  static absl::StatusOr<LinearSpectralCodec> Create(const Eigen::MatrixXd& template_basis,
                                                    const Eigen::VectorXd& template_mass,
                                                    const Eigen::MatrixXd& Ytilde_t,
                                                    const Eigen::MatrixXd& template_xyz,
                                                    const LinearCodecOptions& options);

  // Shape s: `basis` #V_s by >= k1, `mass` #V_s, `Ytilde_s` k1 by k2, `xyz` #V_s by 3 -> z, k2 by 3.
  absl::StatusOr<Eigen::MatrixXd> Encode(const Eigen::MatrixXd& basis, const Eigen::VectorXd& mass,
                                         const Eigen::MatrixXd& Ytilde_s, const Eigen::MatrixXd& xyz) const;
  // z k2 by 3 -> #V_t by 3 on the template.
  absl::StatusOr<Eigen::MatrixXd> Decode(const Eigen::MatrixXd& z) const;

  const LinearCodecOptions& options() const { return options_; }
  const Eigen::MatrixXd& template_basis() const { return basis_t_; }  // #V_t by k1
  const Eigen::MatrixXd& template_Ytilde() const { return Ytilde_t_; }
  const Eigen::MatrixXd& template_xyz() const { return xyz_t_; }
  const Eigen::MatrixXd& template_code() const { return z_t_; }  // k2 by 3

 private:
  LinearSpectralCodec() = default;
  LinearCodecOptions options_;
  Eigen::MatrixXd basis_t_, Ytilde_t_, xyz_t_, z_t_;
};

}  // namespace meshae
