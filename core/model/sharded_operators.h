// The operators of a dataset's shapes computed once across the ranks of a data-parallel training
// (docs/design.md section 14): shape i of the list is read, area-normalised and its operators computed by rank
// i mod W into the operator cache, whose disk tier the ranks share; the stage that follows then reads every
// shape's from there. The map network (core/model/basis_builder.cc) and the matcher kind's shapes
// (core/service/matcher_kind.cc) start with it. Without a group it does nothing: that stage computes as it reads.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/data/dataset.h"
#include "core/spectral/operator_cache.h"

namespace meshae {

namespace distributed {
class DataParallelGroup;  // core/distributed/data_parallel.h
}  // namespace distributed

// Called before each of this rank's shapes: step (1-based) of this rank's `total`, and the shape's name; a non-OK
// return stops this rank (and so every rank).
using ShardedOperatorsProgress = std::function<absl::Status(int64_t step, int64_t total, const std::string& shape)>;

// `options(shape)`: the operator options of dataset shape `shape`. Errors name the shape; a failure on any rank
// stops every rank (distributed::ForEachItemAcrossRanks). `what` names the stage in those errors.
absl::Status ComputeShapeOperatorsAcrossRanks(distributed::DataParallelGroup* group, const Dataset& dataset,
                                              const std::vector<int>& shapes,
                                              const std::function<MeshOperatorOptions(int shape)>& options,
                                              const MeshReadOptions& read, OperatorCache& cache,
                                              const ShardedOperatorsProgress& progress, const std::string& what);

}  // namespace meshae
