#include "core/fmap/latent_basis.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <numeric>
#include <utility>

#include <Eigen/CholmodSupport>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <Eigen/SparseCholesky>
#include <Spectra/SymEigsShiftSolver.h>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"

namespace meshae {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Spectra's shift-invert operator: y = (W - sigma I)^-1 x through one sparse factorisation per shift. W is PSD
// and sigma < 0, so W - sigma I is positive definite and CHOLMOD's supernodal LL^T applies: W is made of dense
// k1 x k1 blocks, where BLAS-3 supernodes factor and solve faster than Eigen's simplicial LDL^T (measured on the
// 80-shape FAUST graph at k1 = 48: docs/benchmarks.md, "CLB + CCLB").
class ShiftInvertOperator {
 public:
  using Scalar = double;
  explicit ShiftInvertOperator(const SparseMatrix& W) : W_(W) {}

  Eigen::Index rows() const { return W_.rows(); }
  Eigen::Index cols() const { return W_.cols(); }
  void set_shift(double sigma) {
    SparseMatrix shifted = W_;
    for (Eigen::Index i = 0; i < shifted.rows(); ++i) shifted.coeffRef(i, i) -= sigma;
    llt_.compute(shifted);
    ok_ = llt_.info() == Eigen::Success;
  }
  void perform_op(const double* x_in, double* y_out) const {
    Eigen::Map<const Eigen::VectorXd> x(x_in, rows());
    Eigen::Map<Eigen::VectorXd> y(y_out, rows());
    y = llt_.solve(x);
    ++applications_;
  }
  bool ok() const { return ok_; }
  int applications() const { return applications_; }

 private:
  const SparseMatrix& W_;
  Eigen::CholmodSupernodalLLT<SparseMatrix> llt_;
  bool ok_ = false;
  mutable int applications_ = 0;
};

// Number of eigenvalues of W below tau, by Sylvester's law of inertia on an LDL^T of W - tau I. -1 if the
// factorisation fails.
int EigenvaluesBelow(const SparseMatrix& W, double tau) {
  SparseMatrix shifted = W;
  for (Eigen::Index i = 0; i < shifted.rows(); ++i) shifted.coeffRef(i, i) -= tau;
  Eigen::SimplicialLDLT<SparseMatrix> ldlt(shifted);
  if (ldlt.info() != Eigen::Success) return -1;
  return static_cast<int>((ldlt.vectorD().array() < 0).count());
}

struct Eigenpairs {
  Eigen::VectorXd values;
  Eigen::MatrixXd vectors;
};

// Explicit ascending sort: neither solver's order is part of its contract we want to rely on.
Eigenpairs SortAscending(const Eigen::VectorXd& values, const Eigen::MatrixXd& vectors, int k) {
  std::vector<int> order(values.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return values[a] < values[b]; });
  Eigenpairs out;
  out.values.resize(k);
  out.vectors.resize(vectors.rows(), k);
  for (int c = 0; c < k; ++c) {
    out.values[c] = values[order[c]];
    out.vectors.col(c) = vectors.col(order[c]);
  }
  return out;
}

Eigenpairs DenseSmallest(const SparseMatrix& W, int k) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(Eigen::MatrixXd(W), Eigen::ComputeEigenvectors);
  return SortAscending(solver.eigenvalues(), solver.eigenvectors(), k);
}

// Above this many rows a dense fallback (after a failed or incomplete sparse solve) would take minutes, as Eigen's
// dense symmetric solver did for 3840 rows (80 shapes at k1 = 48) on the 2-core build machine (docs/benchmarks.md,
// "CLB + CCLB").
constexpr Eigen::Index kDenseFallbackLimit = 2000;

}  // namespace

SparseMatrix AssembleLatentBasisMatrix(const MapNetwork& network) {
  const int k = network.k();
  const int n = network.num_shapes();
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(network.edges().size() * (3 * k * k + k));
  for (size_t e = 0; e < network.edges().size(); ++e) {
    const int i = network.edges()[e].source;
    const int j = network.edges()[e].target;
    const Eigen::MatrixXd& C = network.map(static_cast<int>(e));
    const Eigen::MatrixXd CtC = C.transpose() * C;
    for (int r = 0; r < k; ++r) {
      triplets.emplace_back(j * k + r, j * k + r, 1.0);
      for (int c = 0; c < k; ++c) {
        triplets.emplace_back(i * k + r, i * k + c, CtC(r, c));
        triplets.emplace_back(i * k + r, j * k + c, -C(c, r));  // W_ij -= C_ij^T
        triplets.emplace_back(j * k + r, i * k + c, -C(r, c));  // W_ji -= C_ij
      }
    }
  }
  SparseMatrix W(static_cast<Eigen::Index>(n) * k, static_cast<Eigen::Index>(n) * k);
  W.setFromTriplets(triplets.begin(), triplets.end());  // sums the duplicates
  return W;
}

absl::StatusOr<ConsistentLatentBasis> SolveConsistentLatentBasis(const MapNetwork& network,
                                                                 const LatentBasisOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const int k = options.k1;
  const int n = network.num_shapes();
  if (k < 1) return absl::InvalidArgumentError(absl::StrCat("k1 must be positive, got ", k));
  if (k != network.k()) {
    return absl::InvalidArgumentError(
        absl::StrCat("k1 = ", k, " but the map network's maps are ", network.k(), " by ", network.k()));
  }
  if (options.k2 < 1 || options.k2 > k) {
    return absl::InvalidArgumentError(absl::StrCat("k2 = ", options.k2, " must lie in [1, k1 = ", k, "]"));
  }
  if (absl::Status s = network.CheckConnected(); !s.ok()) return s;
  if (n > 1 && network.edges().empty()) {
    return absl::FailedPreconditionError(absl::StrCat("map network of ", n, " shapes has no edges"));
  }

  const SparseMatrix W = AssembleLatentBasisMatrix(network);
  const Eigen::Index size = W.rows();
  ConsistentLatentBasis result;
  Eigenpairs pairs;
  bool solved = false;
  std::string sparse_failure;
  if (size > options.dense_threshold && size > k + 1) {
    const double mean_diagonal = W.diagonal().mean();
    const double scale = mean_diagonal > 0 ? mean_diagonal : 1.0;
    const double sigma = -options.relative_shift * scale;
    const int ncv = static_cast<int>(std::min<Eigen::Index>(
        size, options.krylov_dimension > 0 ? options.krylov_dimension : std::max(2 * k + 1, k + 32)));
    ShiftInvertOperator op(W);
    try {
      Spectra::SymEigsShiftSolver<ShiftInvertOperator> eigs(op, k, ncv, sigma);
      if (!op.ok()) {
        sparse_failure = "CHOLMOD LL^T of W - sigma I failed";
      } else {
        eigs.init();
        eigs.compute(Spectra::SortRule::LargestMagn, options.max_iterations, options.tolerance,
                     Spectra::SortRule::SmallestAlge);
        result.operator_applications = op.applications();
        if (eigs.info() != Spectra::CompInfo::Successful) {
          sparse_failure = "Spectra shift-invert Lanczos did not converge";
        } else {
          pairs = SortAscending(eigs.eigenvalues(), eigs.eigenvectors(), k);
          // Single-vector Lanczos can miss copies of a repeated eigenvalue; the inertia count catches that.
          const double tau = pairs.values[k - 1] + 1e-6 * std::max(std::abs(pairs.values[k - 1]), scale);
          const int below = EigenvaluesBelow(W, tau);
          if (below == k) {
            solved = true;
          } else {
            sparse_failure = absl::StrCat("inertia count found ", below, " eigenvalues below ", tau,
                                          ", Lanczos found ", k);
          }
        }
      }
    } catch (const std::exception& e) {
      sparse_failure = absl::StrCat("Spectra: ", e.what());
    }
    if (!solved && size > kDenseFallbackLimit) {
      return absl::InternalError(absl::StrCat("CLB sparse eigensolve of W (", size, " rows) failed: ",
                                              sparse_failure, "; too large for the dense fallback"));
    }
  }
  if (!solved) {
    pairs = DenseSmallest(W, k);
    result.dense = true;
  }

  result.w_eigenvalues = pairs.values;
  const double root_n = std::sqrt(static_cast<double>(n));
  result.Y.resize(n);
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(k, k);
  for (int i = 0; i < n; ++i) {
    result.Y[i] = root_n * pairs.vectors.middleRows(static_cast<Eigen::Index>(i) * k, k);
    gram.noalias() += result.Y[i].transpose() * result.Y[i];
  }
  result.constraint_error = (gram - n * Eigen::MatrixXd::Identity(k, k)).cwiseAbs().maxCoeff();
  if (!(result.constraint_error <= options.constraint_tolerance * n)) {
    return absl::InternalError(absl::StrCat("CLB constraint sum Y_i^T Y_i = n I violated by ",
                                            result.constraint_error, " (n = ", n, ")"));
  }
  result.seconds = SecondsSince(start);
  return result;
}

namespace {

// Sub-network of the shapes of one category (edges inside it only), with the local -> network index list.
absl::StatusOr<MapNetwork> CategorySubnetwork(const MapNetwork& network, const std::vector<int>& shapes) {
  std::vector<int> local(network.num_shapes(), -1);
  for (size_t i = 0; i < shapes.size(); ++i) local[shapes[i]] = static_cast<int>(i);
  std::vector<MapNetworkEdge> edges;
  std::vector<Eigen::MatrixXd> maps;
  for (size_t e = 0; e < network.edges().size(); ++e) {
    const MapNetworkEdge& edge = network.edges()[e];
    if (local[edge.source] >= 0 && local[edge.target] >= 0) {
      edges.push_back({local[edge.source], local[edge.target]});
      maps.push_back(network.map(static_cast<int>(e)));
    }
  }
  return MapNetwork::FromFunctionalMaps(static_cast<int>(shapes.size()), std::move(edges), std::move(maps),
                                        network.k());
}

// The rotation R (k by k, orthogonal) maximising trace(R^T M): U V^T for M = U S V^T.
Eigen::MatrixXd ProcrustesRotation(const Eigen::MatrixXd& M) {
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return svd.matrixU() * svd.matrixV().transpose();
}

}  // namespace

absl::StatusOr<ConsistentLatentBasis> SolveCategoryAlignedLatentBasis(const MapNetwork& network,
                                                                      const std::vector<int>& shape_categories,
                                                                      const LatentBasisOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const int n = network.num_shapes();
  const int k = options.k1;
  if (static_cast<int>(shape_categories.size()) != n) {
    return absl::InvalidArgumentError(
        absl::StrCat(shape_categories.size(), " category ids for a network of ", n, " shapes"));
  }
  int num_categories = 0;
  for (int c : shape_categories) {
    if (c < 0) return absl::InvalidArgumentError(absl::StrCat("negative category id ", c));
    num_categories = std::max(num_categories, c + 1);
  }
  if (num_categories <= 1) return SolveConsistentLatentBasis(network, options);
  if (absl::Status s = network.CheckConnected(); !s.ok()) return s;

  // 1. Each category on its own.
  std::vector<std::vector<int>> members(num_categories);
  for (int i = 0; i < n; ++i) members[shape_categories[i]].push_back(i);
  ConsistentLatentBasis result;
  result.Y.resize(n);
  for (int c = 0; c < num_categories; ++c) {
    if (members[c].empty()) return absl::InvalidArgumentError(absl::StrCat("category ", c, " has no shapes"));
    MESHAE_ASSIGN_OR_RETURN(const MapNetwork sub, CategorySubnetwork(network, members[c]));
    absl::StatusOr<ConsistentLatentBasis> clb = SolveConsistentLatentBasis(sub, options);
    if (!clb.ok()) return Annotate(clb.status(), absl::StrCat("CLB of category ", c));
    for (size_t i = 0; i < members[c].size(); ++i) result.Y[members[c][i]] = std::move(clb->Y[i]);
    result.dense = result.dense || clb->dense;
    result.operator_applications += clb->operator_applications;
  }

  // 2. Align the categories' first k2 columns (each category's k2 most consistent directions, the ones the CCLB
  // keeps). For an edge a -> b between categories with rotations R_a, R_b (k2 by k2), the energy
  // ||C_ab Y_a R_a - Y_b R_b||^2 (Y: first k2 columns) depends on R_b, R_a fixed, only through
  // -2 trace(R_b^T Y_b^T C_ab Y_a R_a), and on R_a, R_b fixed, through -2 trace(R_a^T (C_ab Y_a)^T Y_b R_b): each
  // category's best rotation with the others fixed is a Procrustes problem on the sum of those cross terms.
  const int k2 = options.k2;
  std::vector<Eigen::MatrixXd> rotation(num_categories, Eigen::MatrixXd::Identity(k2, k2));
  auto cross_term = [&](int c, const std::vector<bool>& placed) {
    Eigen::MatrixXd M = Eigen::MatrixXd::Zero(k2, k2);
    for (size_t e = 0; e < network.edges().size(); ++e) {
      const MapNetworkEdge& edge = network.edges()[e];
      const int ca = shape_categories[edge.source], cb = shape_categories[edge.target];
      if (ca == cb) continue;
      const Eigen::MatrixXd& C = network.map(static_cast<int>(e));
      const auto Ya = result.Y[edge.source].leftCols(k2);
      const auto Yb = result.Y[edge.target].leftCols(k2);
      if (cb == c && placed[ca]) {
        M.noalias() += Yb.transpose() * C * Ya * rotation[ca];
      } else if (ca == c && placed[cb]) {
        M.noalias() += (C * Ya).transpose() * Yb * rotation[cb];
      }
    }
    return M;
  };
  // Greedy placement (category 0 fixed, then the category most strongly linked to the placed ones), then sweeps.
  std::vector<bool> placed(num_categories, false);
  placed[0] = true;
  for (int round = 1; round < num_categories; ++round) {
    int best = -1;
    double best_norm = -1;
    Eigen::MatrixXd best_M;
    for (int c = 0; c < num_categories; ++c) {
      if (placed[c]) continue;
      Eigen::MatrixXd M = cross_term(c, placed);
      if (M.norm() > best_norm) {
        best_norm = M.norm();
        best = c;
        best_M = std::move(M);
      }
    }
    rotation[best] = ProcrustesRotation(best_M);
    placed[best] = true;
  }
  constexpr int kSweeps = 10;
  for (int sweep = 0; sweep < kSweeps; ++sweep) {
    for (int c = 1; c < num_categories; ++c) rotation[c] = ProcrustesRotation(cross_term(c, placed));
  }
  // Rotating the first k2 columns keeps sum Y_i^T Y_i = n I (those columns are orthogonal to the rest within
  // each category). The columns beyond k2 stay per category, unaligned: nothing downstream uses them.
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(k, k);
  for (int i = 0; i < n; ++i) {
    result.Y[i].leftCols(k2) = result.Y[i].leftCols(k2) * rotation[shape_categories[i]];
    gram.noalias() += result.Y[i].transpose() * result.Y[i];
  }
  // w_eigenvalues: the energy of each column under the whole W (Rayleigh quotients); the eigenvalues of W when
  // the categories are perfectly consistent.
  const SparseMatrix W = AssembleLatentBasisMatrix(network);
  result.w_eigenvalues.resize(k);
  for (int j = 0; j < k; ++j) {
    Eigen::VectorXd y(static_cast<Eigen::Index>(n) * k);
    for (int i = 0; i < n; ++i) y.segment(static_cast<Eigen::Index>(i) * k, k) = result.Y[i].col(j);
    result.w_eigenvalues[j] = y.dot(W * y) / static_cast<double>(n);
  }
  result.constraint_error = (gram - n * Eigen::MatrixXd::Identity(k, k)).cwiseAbs().maxCoeff();
  if (!(result.constraint_error <= options.constraint_tolerance * n)) {
    return absl::InternalError(absl::StrCat("CLB constraint sum Y_i^T Y_i = n I violated by ",
                                            result.constraint_error, " (n = ", n, ")"));
  }
  result.seconds = SecondsSince(start);
  return result;
}

absl::StatusOr<CanonicalLatentBasis> SolveCanonicalLatentBasis(const ConsistentLatentBasis& clb,
                                                               const std::vector<Eigen::VectorXd>& shape_eigenvalues,
                                                               int k2) {
  const auto start = std::chrono::steady_clock::now();
  const int n = static_cast<int>(clb.Y.size());
  if (n < 1) return absl::InvalidArgumentError("CLB has no shapes");
  const int k1 = static_cast<int>(clb.Y[0].rows());
  if (k2 < 1 || k2 > k1) {
    return absl::InvalidArgumentError(absl::StrCat("k2 = ", k2, " must lie in [1, k1 = ", k1, "]"));
  }
  if (static_cast<int>(shape_eigenvalues.size()) != n) {
    return absl::InvalidArgumentError(
        absl::StrCat(shape_eigenvalues.size(), " eigenvalue vectors for ", n, " shapes"));
  }
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(k2, k2);
  for (int i = 0; i < n; ++i) {
    if (clb.Y[i].rows() != k1 || clb.Y[i].cols() < k2) {
      return absl::InvalidArgumentError(absl::StrCat("Y of shape ", i, " is ", clb.Y[i].rows(), " by ",
                                                     clb.Y[i].cols(), ", expected ", k1, " by >= ", k2));
    }
    if (shape_eigenvalues[i].size() < k1) {
      return absl::InvalidArgumentError(absl::StrCat("shape ", i, " has ", shape_eigenvalues[i].size(),
                                                     " eigenvalues, fewer than k1 = ", k1));
    }
    const auto Yi = clb.Y[i].leftCols(k2);
    E.noalias() += Yi.transpose() * shape_eigenvalues[i].head(k1).asDiagonal() * Yi;
  }
  E = 0.5 * (E + E.transpose());  // round-off asymmetry only
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(E, Eigen::ComputeEigenvectors);
  if (solver.info() != Eigen::Success) return absl::InternalError("CCLB eigendecomposition of E failed");
  const Eigenpairs sorted = SortAscending(solver.eigenvalues(), solver.eigenvectors(), k2);

  CanonicalLatentBasis result;
  result.U = sorted.vectors;
  result.limit_eigenvalues = sorted.values / n;
  result.limit_eigenvalues[0] = 0;  // the constant function's eigenvalue, whatever the round-off
  result.Ytilde.resize(n);
  for (int i = 0; i < n; ++i) result.Ytilde[i] = clb.Y[i].leftCols(k2) * result.U;
  // Deterministic signs: the largest-magnitude entry of each column, over all shapes, positive.
  for (int c = 0; c < k2; ++c) {
    double best = 0;
    for (int i = 0; i < n; ++i) {
      Eigen::Index r;
      result.Ytilde[i].col(c).cwiseAbs().maxCoeff(&r);
      if (std::abs(result.Ytilde[i](r, c)) > std::abs(best)) best = result.Ytilde[i](r, c);
    }
    if (best < 0) {
      result.U.col(c) *= -1;
      for (int i = 0; i < n; ++i) result.Ytilde[i].col(c) *= -1;
    }
  }
  result.seconds = SecondsSince(start);
  return result;
}

absl::StatusOr<Eigen::MatrixXd> ShapeBasisFromTemplate(const Eigen::MatrixXd& C_template_to_shape,
                                                       const Eigen::MatrixXd& Ytilde_template) {
  if (C_template_to_shape.size() == 0 || C_template_to_shape.cols() != Ytilde_template.rows()) {
    return absl::InvalidArgumentError(absl::StrCat("C_template_to_shape is ", C_template_to_shape.rows(), " by ",
                                                   C_template_to_shape.cols(), " but Ytilde_template has ",
                                                   Ytilde_template.rows(), " rows"));
  }
  return Eigen::MatrixXd(C_template_to_shape * Ytilde_template);
}

absl::StatusOr<double> LatentBasisConsistencyError(const MapNetwork& network,
                                                   const std::vector<Eigen::MatrixXd>& bases) {
  if (static_cast<int>(bases.size()) != network.num_shapes()) {
    return absl::InvalidArgumentError(
        absl::StrCat(bases.size(), " bases for ", network.num_shapes(), " shapes"));
  }
  for (size_t i = 0; i < bases.size(); ++i) {
    if (bases[i].rows() != network.k() || bases[i].cols() != bases[0].cols()) {
      return absl::InvalidArgumentError(absl::StrCat("basis of shape ", i, " is ", bases[i].rows(), " by ",
                                                     bases[i].cols(), ", expected ", network.k(), " by ",
                                                     bases[0].cols()));
    }
  }
  if (network.edges().empty()) return 0.0;
  double total = 0;
  for (size_t e = 0; e < network.edges().size(); ++e) {
    const Eigen::MatrixXd& Bi = bases[network.edges()[e].source];
    const Eigen::MatrixXd& Bj = bases[network.edges()[e].target];
    const double denom = Bj.norm();
    total += (network.map(static_cast<int>(e)) * Bi - Bj).norm() / (denom > 0 ? denom : 1.0);
  }
  return total / static_cast<double>(network.edges().size());
}

namespace {

absl::StatusOr<LatentBasis> CanonicalFromConsistent(const MapNetwork& network,
                                                    const std::vector<Eigen::VectorXd>& shape_eigenvalues,
                                                    absl::StatusOr<ConsistentLatentBasis> clb,
                                                    const LatentBasisOptions& options) {
  LatentBasis result;
  if (!clb.ok()) return clb.status();
  result.clb = *std::move(clb);
  absl::StatusOr<CanonicalLatentBasis> cclb = SolveCanonicalLatentBasis(result.clb, shape_eigenvalues, options.k2);
  if (!cclb.ok()) return cclb.status();
  result.cclb = *std::move(cclb);
  absl::StatusOr<double> error = LatentBasisConsistencyError(network, result.cclb.Ytilde);
  if (!error.ok()) return error.status();
  result.consistency_error = *error;
  return result;
}

}  // namespace

absl::StatusOr<LatentBasis> ComputeLatentBasis(const MapNetwork& network,
                                               const std::vector<Eigen::VectorXd>& shape_eigenvalues,
                                               const LatentBasisOptions& options) {
  return CanonicalFromConsistent(network, shape_eigenvalues, SolveConsistentLatentBasis(network, options), options);
}

absl::StatusOr<LatentBasis> ComputeLatentBasis(const MapNetwork& network,
                                               const std::vector<Eigen::VectorXd>& shape_eigenvalues,
                                               const std::vector<int>& shape_categories,
                                               const LatentBasisOptions& options) {
  return CanonicalFromConsistent(network, shape_eigenvalues,
                                 SolveCategoryAlignedLatentBasis(network, shape_categories, options), options);
}

}  // namespace meshae
