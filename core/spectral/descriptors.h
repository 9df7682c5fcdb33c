// Intrinsic point descriptors from a Laplace-Beltrami eigenbasis (docs/design.md section 3): the heat kernel
// signature (HKS, Sun et al. 2009) and the wave kernel signature (WKS, Aubry et al. 2011). Both depend only on
// the intrinsic geometry, so they are invariant to rigid motion and nearly invariant to re-tessellation; they are
// the input of axiomatic (model-free) matching.
#pragma once

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace meshae {

struct HksOptions {
  int num_times = 16;
};

struct WksOptions {
  int num_energies = 100;
  double sigma_factor = 7.0;     // sigma = sigma_factor (e_max - e_min) / num_energies
  double min_eigenvalue = 1e-5;  // eigenvalues at or below are dropped (the constant functions)
};

// #V by num_times. t log-spaced between 4 ln 10 / lambda_max and 4 ln 10 / lambda_1 (lambda_1: the first
// eigenvalue above min_eigenvalue); hks(v, t) = sum_k exp(-lambda_k t) phi_k(v)^2. Each column is then scaled
// to unit surface L2 norm (sum_v M_v h_v^2 = 1).
absl::StatusOr<Eigen::MatrixXd> HeatKernelSignature(const Eigen::VectorXd& eigenvalues,
                                                    const Eigen::MatrixXd& eigenvectors,
                                                    const Eigen::VectorXd& mass, const HksOptions& options = {});

// #V by num_energies. Energies log-spaced over [log lambda_1 + 2 sigma, log lambda_max - 2 sigma];
// wks(v, e) = sum_k exp(-(e - log lambda_k)^2 / (2 sigma^2)) phi_k(v)^2 / sum_k exp(...). Columns scaled to
// unit surface L2 norm.
absl::StatusOr<Eigen::MatrixXd> WaveKernelSignature(const Eigen::VectorXd& eigenvalues,
                                                    const Eigen::MatrixXd& eigenvectors,
                                                    const Eigen::VectorXd& mass, const WksOptions& options = {});

// Scales each column of D to sum_v M_v D_vc^2 = 1 (columns of zero norm are left at zero).
void NormalizeColumnsSurfaceL2(Eigen::MatrixXd& D, const Eigen::VectorXd& mass);

}  // namespace meshae
