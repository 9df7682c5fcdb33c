// Internal to core/spectral's eigensolver: the pieces the single-shift, sliced and block modes share.
#pragma once

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include <Eigen/CholmodSupport>
#include <Eigen/Core>
#include <Eigen/SparseCholesky>

#include "core/spectral/eigensolver.h"

namespace meshae::eigensolver_internal {

// Abstracts the sparse factorisation so Spectra's operator does not care which library solves.
class ShiftedSolver {
 public:
  virtual ~ShiftedSolver() = default;
  // Factors K; false when K is not (numerically) positive definite.
  virtual bool Factor(const SparseMatrixD& K) = 0;
  virtual void Solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const = 0;
};

class CholmodSolver final : public ShiftedSolver {
 public:
  bool Factor(const SparseMatrixD& K) override {
    solver_.compute(K);
    return solver_.info() == Eigen::Success;
  }
  void Solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const override { x = solver_.solve(b); }

 private:
  Eigen::CholmodSupernodalLLT<SparseMatrixD, Eigen::Lower> solver_;
};

class EigenLdltSolver final : public ShiftedSolver {
 public:
  bool Factor(const SparseMatrixD& K) override {
    solver_.compute(K);
    if (solver_.info() != Eigen::Success) return false;
    return (solver_.vectorD().array() > 0).all();  // LDLT succeeds on indefinite matrices too
  }
  void Solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const override { x = solver_.solve(b); }

 private:
  Eigen::SimplicialLDLT<SparseMatrixD, Eigen::Lower, Eigen::AMDOrdering<int>> solver_;
};

// Spectra operator y = (A - sigma I)^-1 x with A = D^-1/2 L D^-1/2, i.e. y = D^1/2 K^-1 D^1/2 x.
class ShiftInvertOperator {
 public:
  using Scalar = double;
  // `cancel` (optional) is checked before every application, where it throws CancelledWork; only for a solver
  // driven by one thread.
  ShiftInvertOperator(const ShiftedSolver& solver, const Eigen::VectorXd& sqrt_mass, CancelCheck cancel = nullptr)
      : solver_(solver), sqrt_mass_(sqrt_mass), cancel_(std::move(cancel)), b_(sqrt_mass.size()),
        x_(sqrt_mass.size()) {}
  Eigen::Index rows() const { return sqrt_mass_.size(); }
  Eigen::Index cols() const { return sqrt_mass_.size(); }
  void set_shift(double) {}  // the shift is baked into the factorisation
  void perform_op(const double* x_in, double* y_out) const {
    CancelPoint(cancel_);
    const Eigen::Index n = rows();
    b_ = Eigen::Map<const Eigen::VectorXd>(x_in, n).cwiseProduct(sqrt_mass_);
    solver_.Solve(b_, x_);
    Eigen::Map<Eigen::VectorXd>(y_out, n) = x_.cwiseProduct(sqrt_mass_);
    ++applications_;
  }
  int64_t applications() const { return applications_; }

 private:
  const ShiftedSolver& solver_;
  const Eigen::VectorXd& sqrt_mass_;
  const CancelCheck cancel_;
  mutable Eigen::VectorXd b_, x_;
  mutable int64_t applications_ = 0;
};

inline void FixSigns(Eigen::MatrixXd& vectors) {
  for (Eigen::Index c = 0; c < vectors.cols(); ++c) {
    Eigen::Index arg;
    vectors.col(c).cwiseAbs().maxCoeff(&arg);
    if (vectors(arg, c) < 0) vectors.col(c) *= -1.0;
  }
}

// Sorts ascending, clamps lambda_0 >= 0 and fixes the signs: every mode ends here.
inline void Finish(EigenBasis& basis) {
  // Spectra returns largest-magnitude-first for the shift-inverted operator; sort explicitly.
  const Eigen::Index k = basis.values.size();
  std::vector<Eigen::Index> order(k);
  for (Eigen::Index i = 0; i < k; ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](Eigen::Index a, Eigen::Index b) { return basis.values(a) < basis.values(b); });
  Eigen::VectorXd values(k);
  Eigen::MatrixXd vectors(basis.vectors.rows(), k);
  for (Eigen::Index i = 0; i < k; ++i) {
    values(i) = basis.values(order[i]);
    vectors.col(i) = basis.vectors.col(order[i]);
  }
  if (k > 0) values(0) = std::max(values(0), 0.0);
  basis.values = std::move(values);
  basis.vectors = std::move(vectors);
  FixSigns(basis.vectors);
}

}  // namespace meshae::eigensolver_internal
