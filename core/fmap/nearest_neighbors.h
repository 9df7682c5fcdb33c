// Exact nearest-neighbour search among the rows of a point matrix: the hot loop of fmap -> p2p conversion and
// ZoomOut (docs/design.md section 3), in 30-120 dimensions with ~5k points and ~5k queries per call.
//
// Two backends behind one small interface:
//  - kBlasBruteForce (default): double precision, argmin_u ||p_u||^2 - 2 p_u . q over blocks of queries, each
//    block one GEMM (core/spectral/eigensolver_gemm.h: AVX-512 where available, else dgemm), so memory stays at
//    #points x block doubles.
//  - kFaissFlat: faiss::IndexFlatL2 (float32; Faiss has no double index). Exact in float arithmetic.
// Neither can reuse an index across ZoomOut iterations: both the points (Phi_s C^T) and the queries (Phi_t[:, :k])
// change with every iteration, so "building" is only a copy (Faiss) or a norm computation (brute force).
//
// Why the default: measured with tests/core/fmap/fmap_benchmark_test.cc (DISABLED_NearestNeighborBackends;
// build-fmap/bin/fmap_test --gtest_also_run_disabled_tests --gtest_filter='*NearestNeighborBackends*'):
// 5000 queries among 5000 points in 30, 60 and 120 dimensions, eigenfunction embeddings of two tessellations of
// one synthetic quadruped (points Phi_s[:, :k] C^T with C from a nearest-position p2p, so near-ties are
// realistic), at low and at high load; the times are in docs/benchmarks.md, "Matching". Float precision is enough
// for the argmin at these sizes (no query changed its neighbour). Speed is a tie on an idle machine, but in the
// real hot loop, exact ZoomOut 30 -> 120 on FAUST_r (31 searches, 5k x 5k), BLAS is faster than Faiss (float
// copies per call; Faiss's OpenMP threads also degrade badly when the cores are shared, as the high-load runs
// show). Hence the double brute force as the default.
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace meshae {

enum class NearestNeighborBackend {
  kBlasBruteForce,  // double, blocked GEMM
  kFaissFlat,       // faiss::IndexFlatL2, float32
};

struct NearestNeighborOptions {
  NearestNeighborBackend backend = NearestNeighborBackend::kBlasBruteForce;
  int threads = 1;                       // GEMM threads of the brute force (Faiss uses its OpenMP setting); 1: see eigensolver.h
  int64_t block_bytes = int64_t{16} << 20;  // brute force: bound on the #points x block distance buffer
};

// Rows are points. Build once, query many times.
class NearestNeighborIndex {
 public:
  virtual ~NearestNeighborIndex() = default;
  // InvalidArgument for an empty or non-finite point set.
  virtual absl::Status Build(const Eigen::MatrixXd& points) = 0;
  // For each row of `queries` (same column count as the points), the index of its nearest point (ties: the
  // smallest index for the brute force). InvalidArgument on a dimension mismatch, FailedPrecondition before Build.
  virtual absl::StatusOr<std::vector<int>> Query(const Eigen::MatrixXd& queries) const = 0;
};

std::unique_ptr<NearestNeighborIndex> MakeNearestNeighborIndex(const NearestNeighborOptions& options = {});

// One-shot: Build(points) then Query(queries).
absl::StatusOr<std::vector<int>> NearestNeighbors(const Eigen::MatrixXd& points, const Eigen::MatrixXd& queries,
                                                  const NearestNeighborOptions& options = {});

}  // namespace meshae
