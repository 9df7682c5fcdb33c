#include "core/fmap/sampling.h"

#include <limits>

#include <Eigen/Core>

#include "absl/strings/str_cat.h"

namespace meshae {

namespace {

// FPS; `owner` (when not null) receives, per vertex, the position in the sample list of its nearest sample.
absl::StatusOr<std::vector<int>> Sample(const VertexMatrix& V, int count, int first, std::vector<int>* owner) {
  const int64_t n = V.rows();
  if (count < 1 || count > n) {
    return absl::InvalidArgumentError(absl::StrCat("farthest point sampling: count ", count, " outside [1, ", n, "]"));
  }
  if (first < 0 || first >= n) {
    return absl::InvalidArgumentError(absl::StrCat("farthest point sampling: first vertex ", first, " not in [0, ",
                                                   n, ")"));
  }
  std::vector<int> samples;
  samples.reserve(count);
  Eigen::VectorXd distance = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  if (owner) owner->assign(n, 0);
  int next = first;
  for (int i = 0; i < count; ++i) {
    samples.push_back(next);
    const Eigen::VectorXd to_next = (V.rowwise() - V.row(next)).rowwise().squaredNorm();
    if (owner) {
      for (int64_t v = 0; v < n; ++v) {
        if (to_next[v] < distance[v]) (*owner)[v] = i;
      }
    }
    distance = distance.cwiseMin(to_next);
    Eigen::Index farthest;
    distance.maxCoeff(&farthest);
    next = static_cast<int>(farthest);
  }
  return samples;
}

}  // namespace

absl::StatusOr<std::vector<int>> FarthestPointSampling(const VertexMatrix& V, int count, int first) {
  return Sample(V, count, first, nullptr);
}

absl::StatusOr<WeightedSamples> FarthestPointSamplingWithWeights(const VertexMatrix& V, const Eigen::VectorXd& mass,
                                                                 int count, int first) {
  if (mass.size() != V.rows()) {
    return absl::InvalidArgumentError(
        absl::StrCat("farthest point sampling: ", mass.size(), " masses for ", V.rows(), " vertices"));
  }
  std::vector<int> owner;
  WeightedSamples out;
  auto samples = Sample(V, count, first, &owner);
  if (!samples.ok()) return samples.status();
  out.vertices = std::move(samples).value();
  out.weights = Eigen::VectorXd::Zero(count);
  for (int64_t v = 0; v < V.rows(); ++v) out.weights[owner[v]] += mass[v];
  return out;
}

}  // namespace meshae
