#include "core/service/basis_stage.h"

#include <algorithm>

#include "core/common/status_macros.h"

namespace meshae {

BasisBuildProgressCallback BasisProgress(const ModelTrainingCallback& progress) {
  return [progress](const BasisBuildProgress& p) -> absl::Status {
    if (!progress) return absl::OkStatus();
    ModelTrainingProgress m;
    m.stage = p.stage;
    m.step = p.step;
    m.total = p.total;
    m.item = p.item;
    return progress(m);
  };
}

absl::StatusOr<BasisStage> RunBasisStage(const KindTrainingInput& input, int template_k_eig) {
  BasisStage stage;
  stage.build = input.spec.build;
  stage.build.cache = &input.cache;
  stage.build.parallel = input.spec.parallel;
  stage.build.template_k_eig = std::max(stage.build.template_k_eig, template_k_eig);
  MESHAE_ASSIGN_OR_RETURN(stage.built, BuildLatentBasis(input.dataset, input.split.train, stage.build,
                                                        BasisProgress(input.progress)));
  stage.built.basis.config.split = input.split.name;
  stage.built.basis.config.dataset = input.spec.dataset_label;
  const BasisBuildReport& report = stage.built.report;
  stage.config = {{"k1", stage.build.k1},
                  {"k2", stage.build.k2},
                  {"maps", PointMapSourceName(stage.build.maps)},
                  {"category_aligned", stage.build.align_categories}};
  stage.metrics = {{"consistency_error", report.consistency_error},
                   {"clb_constraint_error", report.clb_constraint_error}};
  stage.training = {{"dataset", input.spec.dataset_label},
                    {"split", input.split.name},
                    {"shapes", report.shape_names.size()},
                    {"edges", report.edges},
                    {"ground_truth_edges", report.ground_truth_edges},
                    {"axiomatic_edges", report.axiomatic_edges},
                    {"learned_edges", report.learned_edges},
                    {"basis_seconds", report.seconds.total}};
  nlohmann::json categories = nlohmann::json::array();
  for (const BasisTemplate& t : stage.built.basis.templates) categories.push_back(t.category);
  stage.training["categories"] = categories;
  return stage;
}

}  // namespace meshae
