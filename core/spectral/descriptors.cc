#include "core/spectral/descriptors.h"

#include <cmath>
#include <vector>

#include "absl/strings/str_format.h"

namespace meshae {
namespace {

absl::Status CheckInputs(const Eigen::VectorXd& values, const Eigen::MatrixXd& vectors, const Eigen::VectorXd& mass,
                         int columns, const char* what) {
  if (vectors.cols() != values.size()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: %d eigenvalues but %d eigenvectors", what, values.size(), vectors.cols()));
  }
  if (vectors.rows() != mass.size()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: eigenvectors have %d rows but the mass has %d", what, vectors.rows(), mass.size()));
  }
  if (columns <= 0) return absl::InvalidArgumentError(absl::StrFormat("%s: need at least one column", what));
  return absl::OkStatus();
}

// Indices of the eigenvalues above the threshold, and the squared eigenvectors restricted to them.
struct UsableSpectrum {
  Eigen::VectorXd values;
  Eigen::MatrixXd squared;  // #V by m, phi_k(v)^2
};

absl::StatusOr<UsableSpectrum> KeepAbove(const Eigen::VectorXd& values, const Eigen::MatrixXd& vectors,
                                         double threshold, const char* what) {
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = 0; i < values.size(); ++i)
    if (values(i) > threshold) keep.push_back(i);
  if (keep.size() < 2) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s needs at least two eigenvalues above %g, got %d", what, threshold, keep.size()));
  }
  UsableSpectrum s;
  s.values.resize(keep.size());
  s.squared.resize(vectors.rows(), keep.size());
  for (size_t j = 0; j < keep.size(); ++j) {
    s.values(j) = values(keep[j]);
    s.squared.col(j) = vectors.col(keep[j]).array().square().matrix();
  }
  return s;
}

}  // namespace

void NormalizeColumnsSurfaceL2(Eigen::MatrixXd& D, const Eigen::VectorXd& mass) {
  for (Eigen::Index c = 0; c < D.cols(); ++c) {
    const double norm = std::sqrt((D.col(c).array().square() * mass.array()).sum());
    if (norm > 0) D.col(c) /= norm;
  }
}

absl::StatusOr<Eigen::MatrixXd> HeatKernelSignature(const Eigen::VectorXd& eigenvalues,
                                                    const Eigen::MatrixXd& eigenvectors, const Eigen::VectorXd& mass,
                                                    const HksOptions& options) {
  if (auto s = CheckInputs(eigenvalues, eigenvectors, mass, options.num_times, "HKS"); !s.ok()) return s;
  // The constant eigenfunction contributes the same to every vertex: drop it like WKS does.
  absl::StatusOr<UsableSpectrum> spectrum = KeepAbove(eigenvalues, eigenvectors, 1e-5, "HKS");
  if (!spectrum.ok()) return spectrum.status();
  const double lambda_min = spectrum->values.minCoeff(), lambda_max = spectrum->values.maxCoeff();
  const double log_t_min = std::log(4.0 * std::log(10.0) / lambda_max);
  const double log_t_max = std::log(4.0 * std::log(10.0) / lambda_min);
  const int nt = options.num_times;
  Eigen::MatrixXd weights(spectrum->values.size(), nt);  // exp(-lambda_k t_j)
  for (int j = 0; j < nt; ++j) {
    const double t = std::exp(nt == 1 ? log_t_min : log_t_min + (log_t_max - log_t_min) * j / (nt - 1));
    weights.col(j) = (-spectrum->values.array() * t).exp().matrix();
  }
  Eigen::MatrixXd hks = spectrum->squared * weights;
  NormalizeColumnsSurfaceL2(hks, mass);
  return hks;
}

absl::StatusOr<Eigen::MatrixXd> WaveKernelSignature(const Eigen::VectorXd& eigenvalues,
                                                    const Eigen::MatrixXd& eigenvectors, const Eigen::VectorXd& mass,
                                                    const WksOptions& options) {
  if (auto s = CheckInputs(eigenvalues, eigenvectors, mass, options.num_energies, "WKS"); !s.ok()) return s;
  absl::StatusOr<UsableSpectrum> spectrum = KeepAbove(eigenvalues, eigenvectors, options.min_eigenvalue, "WKS");
  if (!spectrum.ok()) return spectrum.status();
  const Eigen::ArrayXd log_lambda = spectrum->values.array().log();
  const int ne = options.num_energies;
  double e_min = log_lambda.minCoeff(), e_max = log_lambda.maxCoeff();
  const double sigma = options.sigma_factor * (e_max - e_min) / ne;
  e_min += 2 * sigma;
  e_max -= 2 * sigma;
  Eigen::MatrixXd weights(spectrum->values.size(), ne);
  for (int j = 0; j < ne; ++j) {
    const double e = ne == 1 ? 0.5 * (e_min + e_max) : e_min + (e_max - e_min) * j / (ne - 1);
    Eigen::ArrayXd w = (-(e - log_lambda).square() / (2 * sigma * sigma)).exp();
    const double total = w.sum();
    weights.col(j) = total > 0 ? Eigen::VectorXd(w / total) : Eigen::VectorXd(w);
  }
  Eigen::MatrixXd wks = spectrum->squared * weights;
  NormalizeColumnsSurfaceL2(wks, mass);
  return wks;
}

}  // namespace meshae
