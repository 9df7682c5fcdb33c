#include "core/fmap/nearest_neighbors.h"

#include <algorithm>
#include <exception>
#include <limits>
#include <string>

#include <faiss/IndexFlat.h>

#include "absl/strings/str_cat.h"
#include "core/spectral/eigensolver_gemm.h"

namespace meshae {
namespace {

absl::Status CheckPoints(const Eigen::MatrixXd& points) {
  if (points.rows() == 0 || points.cols() == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("nearest neighbours: empty point set (", points.rows(), " by ", points.cols(), ")"));
  }
  if (points.rows() > std::numeric_limits<int>::max()) {
    return absl::InvalidArgumentError(absl::StrCat("nearest neighbours: too many points: ", points.rows()));
  }
  if (!points.allFinite()) return absl::InvalidArgumentError("nearest neighbours: non-finite point coordinates");
  return absl::OkStatus();
}

absl::Status CheckQueries(const Eigen::MatrixXd& queries, int64_t dims, bool built) {
  if (!built) return absl::FailedPreconditionError("nearest neighbours: Query before Build");
  if (queries.cols() != dims) {
    return absl::InvalidArgumentError(
        absl::StrCat("nearest neighbours: queries have ", queries.cols(), " columns, points have ", dims));
  }
  if (!queries.allFinite()) return absl::InvalidArgumentError("nearest neighbours: non-finite query coordinates");
  return absl::OkStatus();
}

class BlasBruteForceIndex : public NearestNeighborIndex {
 public:
  explicit BlasBruteForceIndex(const NearestNeighborOptions& options) : options_(options) {}

  absl::Status Build(const Eigen::MatrixXd& points) override {
    if (absl::Status s = CheckPoints(points); !s.ok()) return s;
    points_ = points;
    squared_norms_ = points_.rowwise().squaredNorm();
    built_ = true;
    return absl::OkStatus();
  }

  absl::StatusOr<std::vector<int>> Query(const Eigen::MatrixXd& queries) const override {
    if (absl::Status s = CheckQueries(queries, points_.cols(), built_); !s.ok()) return s;
    const int64_t m = points_.rows(), nq = queries.rows();
    std::vector<int> nearest(nq);
    if (nq == 0) return nearest;
    // Queries as columns, so that a block of queries is a contiguous k by b panel and each column of the
    // product (one query against every point) is contiguous for the argmin.
    const Eigen::MatrixXd qt = queries.transpose();
    const int64_t block = std::clamp<int64_t>(options_.block_bytes / (8 * m), 1, nq);
    Eigen::MatrixXd dots(m, block);
    for (int64_t q0 = 0; q0 < nq; q0 += block) {
      const int64_t b = std::min(block, nq - q0);
      auto panel = dots.leftCols(b);
      // -2 p . q; ||q||^2 is constant per query and does not change the argmin.
      GemmNN(-2.0, points_, qt.middleCols(q0, b), 0.0, panel, options_.threads);
      for (int64_t j = 0; j < b; ++j) {
        const double* col = panel.col(j).data();
        const double* norms = squared_norms_.data();
        double best = std::numeric_limits<double>::infinity();
        int64_t best_index = 0;
        for (int64_t u = 0; u < m; ++u) {
          const double d = norms[u] + col[u];
          if (d < best) {
            best = d;
            best_index = u;
          }
        }
        nearest[q0 + j] = static_cast<int>(best_index);
      }
    }
    return nearest;
  }

 private:
  NearestNeighborOptions options_;
  Eigen::MatrixXd points_;  // #points by d
  Eigen::VectorXd squared_norms_;
  bool built_ = false;
};

using RowMajorMatrixF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

class FaissFlatIndex : public NearestNeighborIndex {
 public:
  absl::Status Build(const Eigen::MatrixXd& points) override {
    if (absl::Status s = CheckPoints(points); !s.ok()) return s;
    try {
      index_ = std::make_unique<faiss::IndexFlatL2>(points.cols());
      const RowMajorMatrixF pf = points.cast<float>();
      index_->add(pf.rows(), pf.data());
    } catch (const std::exception& e) {
      index_.reset();
      return absl::InternalError(absl::StrCat("faiss IndexFlatL2 build failed: ", e.what()));
    }
    return absl::OkStatus();
  }

  absl::StatusOr<std::vector<int>> Query(const Eigen::MatrixXd& queries) const override {
    const int64_t dims = index_ ? index_->d : 0;
    if (absl::Status s = CheckQueries(queries, dims, index_ != nullptr); !s.ok()) return s;
    const int64_t nq = queries.rows();
    std::vector<int> nearest(nq);
    if (nq == 0) return nearest;
    const RowMajorMatrixF qf = queries.cast<float>();
    std::vector<float> distances(nq);
    std::vector<faiss::Index::idx_t> labels(nq);
    try {
      index_->search(nq, qf.data(), 1, distances.data(), labels.data());
    } catch (const std::exception& e) {
      return absl::InternalError(absl::StrCat("faiss IndexFlatL2 search failed: ", e.what()));
    }
    for (int64_t i = 0; i < nq; ++i) {
      if (labels[i] < 0) return absl::InternalError(absl::StrCat("faiss found no neighbour for query ", i));
      nearest[i] = static_cast<int>(labels[i]);
    }
    return nearest;
  }

 private:
  std::unique_ptr<faiss::IndexFlatL2> index_;
};

}  // namespace

std::unique_ptr<NearestNeighborIndex> MakeNearestNeighborIndex(const NearestNeighborOptions& options) {
  switch (options.backend) {
    case NearestNeighborBackend::kFaissFlat:
      return std::make_unique<FaissFlatIndex>();
    case NearestNeighborBackend::kBlasBruteForce:
      break;
  }
  return std::make_unique<BlasBruteForceIndex>(options);
}

absl::StatusOr<std::vector<int>> NearestNeighbors(const Eigen::MatrixXd& points, const Eigen::MatrixXd& queries,
                                                  const NearestNeighborOptions& options) {
  std::unique_ptr<NearestNeighborIndex> index = MakeNearestNeighborIndex(options);
  if (absl::Status s = index->Build(points); !s.ok()) return s;
  return index->Query(queries);
}

}  // namespace meshae
