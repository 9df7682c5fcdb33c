#include "core/model/sharded_operators.h"

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/distributed/sharded_work.h"
#include "core/mesh/normalization.h"

namespace meshae {

absl::Status ComputeShapeOperatorsAcrossRanks(distributed::DataParallelGroup* group, const Dataset& dataset,
                                              const std::vector<int>& shapes,
                                              const std::function<MeshOperatorOptions(int shape)>& options,
                                              const MeshReadOptions& read, OperatorCache& cache,
                                              const ShardedOperatorsProgress& progress, const std::string& what) {
  if (group == nullptr) return absl::OkStatus();
  const int64_t count = static_cast<int64_t>(shapes.size());
  const int64_t mine = distributed::ItemsOfThisRank(group, count);
  int64_t step = 0;
  return distributed::ForEachItemAcrossRanks(
      group, count,
      [&](int64_t i) -> absl::Status {
        const DatasetShape& shape = dataset.shapes[shapes[i]];
        if (progress) MESHAE_RETURN_IF_ERROR(progress(++step, mine, shape.name));
        absl::StatusOr<TriMesh> mesh = LoadShapeMesh(dataset, shapes[i], read);
        const absl::Status normalized = mesh.ok() ? NormalizeArea(*mesh).status() : mesh.status();
        if (!normalized.ok()) return Annotate(normalized, absl::StrCat("shape '", shape.name, "'"));
        return Annotate(cache.GetOrCompute(*mesh, options(shapes[i])).status(),
                        absl::StrCat("operators of shape '", shape.name, "'"));
      },
      what);
}

}  // namespace meshae
