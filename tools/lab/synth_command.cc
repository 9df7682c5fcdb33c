// meshae-lab synth OUTDIR [--seed N]: writes the built-in synthetic shape collection (meshes, ground-truth
// correspondences, manifest) in the FAUST_r layout described in core/data/synthetic_collection.h.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>

#include "core/common/timer.h"
#include "core/data/synthetic_collection.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"

namespace meshae::lab {
namespace {

struct SynthOptions {
  std::string output_dir;
  SyntheticCollectionOptions collection;
};

int RunSynth(const SynthOptions& options) {
  Stopwatch watch;
  absl::StatusOr<SyntheticCollection> collection = GenerateSyntheticCollection(options.collection);
  if (!collection.ok()) return Fail(collection.status());
  const double generate_seconds = watch.Lap();
  if (absl::Status s = WriteSyntheticCollection(*collection, options.output_dir); !s.ok()) return Fail(s);
  const double write_seconds = watch.Lap();

  int64_t min_v = INT64_MAX, max_v = 0;
  for (const SyntheticShape& shape : collection->shapes) {
    min_v = std::min(min_v, shape.mesh.num_vertices());
    max_v = std::max(max_v, shape.mesh.num_vertices());
  }
  std::printf("%zu shapes in %zu categories (", collection->shapes.size(), collection->categories.size());
  for (size_t i = 0; i < collection->categories.size(); ++i) {
    std::printf("%s%s", i ? ", " : "", ShapeCategoryName(collection->categories[i].category));
  }
  std::printf("), %lld-%lld vertices, seed %llu\n", static_cast<long long>(min_v), static_cast<long long>(max_v),
              static_cast<unsigned long long>(options.collection.seed));
  std::printf("written to %s in %.2f s (generate %.2f s, write %.2f s)\n", options.output_dir.c_str(),
              generate_seconds + write_seconds, generate_seconds, write_seconds);
  return kExitOk;
}

}  // namespace

void RegisterSynthCommand(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<SynthOptions>();
  CLI::App* cmd = app.add_subcommand("synth", "generate the built-in synthetic shape collection");
  cmd->add_option("output_dir", options->output_dir, "output directory")->required();
  cmd->add_option("--seed", options->collection.seed, "random seed (same seed, same files)");
  cmd->add_option("--shapes-per-category", options->collection.shapes_per_category, "shapes per category")
      ->check(CLI::Range(1, 10000));
  cmd->add_option("--min-vertices", options->collection.min_vertices)->check(CLI::Range(8, 10000000));
  cmd->add_option("--max-vertices", options->collection.max_vertices)->check(CLI::Range(8, 10000000));
  cmd->callback([options, &exit_code] { exit_code = RunSynth(*options); });
}

}  // namespace meshae::lab
