// meshae-lab fmn --dataset DIR --maps gt|axiomatic --k1 48 --k2 45 --out BASIS_DIR [--split NAME] [--json]:
// builds the functional map network of a dataset's shapes (a split's train shapes; all of them by default), its
// CLB and CCLB, and saves the basis (core/model/saved_basis.h) that the linear codec and the server load.
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "core/common/timer.h"
#include "core/data/dataset.h"
#include "core/model/basis_builder.h"
#include "core/model/saved_basis.h"
#include "tools/lab/basis_settings.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"

namespace meshae::lab {
namespace {

struct FmnOptions {
  std::string dataset_path;
  std::string out_dir;
  bool json = false;
  BasisFlags basis;
};

int RunFmn(FmnOptions options) {
  Stopwatch total;
  if (absl::Status s = ApplyBasisFlags(options.basis); !s.ok()) return Fail(s);
  absl::StatusOr<Dataset> dataset = LoadDataset(options.dataset_path);
  if (!dataset.ok()) return Fail(dataset.status(), options.dataset_path);
  absl::StatusOr<const DatasetSplit*> split = dataset->Split(options.basis.split.empty() ? "all" : options.basis.split);
  if (!split.ok()) return Fail(split.status(), options.dataset_path);

  absl::StatusOr<BuiltBasis> built =
      BuildLatentBasis(*dataset, (*split)->train, options.basis.build, StderrProgress());
  if (!built.ok()) return Fail(built.status(), options.dataset_path);
  built->basis.config.split = (*split)->name;
  Stopwatch write_watch;
  if (absl::Status s = WriteSavedBasis(built->basis, options.out_dir); !s.ok()) return Fail(s, options.out_dir);
  const double write_seconds = write_watch.Seconds();

  const BasisBuildReport& report = built->report;
  const SavedBasis& basis = built->basis;
  if (options.json) {
    nlohmann::json out = BasisReportJson(report, basis);
    out["dataset"] = options.dataset_path;
    out["split"] = (*split)->name;
    out["out"] = options.out_dir;
    out["limit_eigenvalues"] = std::vector<double>(basis.limit_eigenvalues.data(),
                                                   basis.limit_eigenvalues.data() + basis.limit_eigenvalues.size());
    out["seconds"]["write"] = write_seconds;
    out["seconds"]["total"] = total.Seconds();
    std::cout << out.dump(2) << "\n";
    return kExitOk;
  }
  std::printf("%zu shapes (%s split, train), %d directed edges (%d ground truth, %d axiomatic), %zu templates\n",
              report.shape_names.size(), (*split)->name.c_str(), report.edges, report.ground_truth_edges,
              report.axiomatic_edges, basis.templates.size());
  std::printf("k1 %d, k2 %d: consistency error %.3g, CLB constraint error %.3g\n", basis.config.k1, basis.config.k2,
              report.consistency_error, report.clb_constraint_error);
  std::printf("limit eigenvalues:");
  for (int i = 0; i < std::min<int>(8, basis.limit_eigenvalues.size()); ++i) {
    std::printf(" %.4g", basis.limit_eigenvalues[i]);
  }
  std::printf("%s\n", basis.limit_eigenvalues.size() > 8 ? " ..." : "");
  std::printf("saved to %s; %.2f s (read %.2f, operators %.2f, maps %.2f, basis %.2f, write %.2f)\n",
              options.out_dir.c_str(), total.Seconds(), report.seconds.read, report.seconds.operators,
              report.seconds.maps, report.seconds.basis, write_seconds);
  return kExitOk;
}

}  // namespace

void RegisterFmnCommand(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<FmnOptions>();
  CLI::App* cmd = app.add_subcommand("fmn", "functional map network + CLB/CCLB of a dataset, saved as a basis");
  cmd->add_option("--dataset", options->dataset_path, "dataset directory (core/data/dataset.h layouts)")
      ->required();
  cmd->add_option("--out", options->out_dir, "basis directory to write (replaced if it is a basis)")->required();
  cmd->add_flag("--json", options->json, "print a JSON report");
  AddBasisFlags(cmd, options->basis);
  cmd->callback([options, &exit_code] { exit_code = RunFmn(*options); });
}

}  // namespace meshae::lab
