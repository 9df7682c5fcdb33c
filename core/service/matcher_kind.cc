#include "core/service/matcher_kind.h"

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/common/file_util.h"
#include "core/common/status_macros.h"
#include "core/distributed/sharded_work.h"
#include "core/mesh/normalization.h"
#include "core/model/learned_matcher_internal.h"
#include "core/model/matcher_training.h"
#include "core/model/sharded_operators.h"

namespace meshae {
namespace {

using Json = nlohmann::json;

constexpr int64_t kMaxMatcherWeightsBytes = int64_t{1} << 30;

}  // namespace

std::string MatcherTrainingOptionsJson(const MatcherTrainingOptions& o) {
  const Json j = {{"epochs", o.epochs},
                  {"shapes_per_step", o.shapes_per_step},
                  {"learning_rate", o.learning_rate},
                  {"lr_step_epochs", o.lr_step_epochs},
                  {"lr_gamma", o.lr_gamma},
                  {"gradient_clip", o.gradient_clip},
                  {"coupling_weight", o.loss.coupling_weight},
                  {"coupling_vertices", o.loss.coupling_vertices},
                  {"coupling_temperature", o.loss.coupling_temperature},
                  {"augment_rotation_axis", o.augment_rotation_axis},
                  {"seed", o.seed},
                  {"matmul_precision", std::string(nn::MatmulPrecisionName(o.matmul_precision))},
                  {"groups_per_step", o.groups_per_step}};
  return j.dump();
}

absl::StatusOr<TrainedModel> TrainMatcherKind(const KindTrainingInput& input) {
  const ModelTrainingSpec& spec = input.spec;
  MESHAE_ASSIGN_OR_RETURN(std::shared_ptr<LearnedMatcher> matcher, LearnedMatcher::Create(spec.matcher));
  const MeshOperatorOptions op_options = matcher->OperatorOptions({}, std::max(1, spec.build.threads));
  const std::vector<int>& train = input.split.train;
  const auto report = [&](int64_t step, int64_t total, const std::string& item) -> absl::Status {
    if (!input.progress) return absl::OkStatus();
    ModelTrainingProgress p;
    p.stage = "operators";
    p.step = step;
    p.total = total;
    p.item = item;
    return input.progress(p);
  };
  const auto load = [&](int index) -> absl::StatusOr<TriMesh> {
    MESHAE_ASSIGN_OR_RETURN(TriMesh mesh, LoadShapeMesh(input.dataset, index, spec.build.mesh_read));
    MESHAE_RETURN_IF_ERROR(Annotate(NormalizeArea(mesh).status(), input.dataset.shapes[index].name));
    return mesh;
  };
  // Data-parallel: each shape's operators on one rank, into the cache's shared disk tier, read below.
  distributed::DataParallelGroup* group = spec.parallel.get();
  MESHAE_RETURN_IF_ERROR(ComputeShapeOperatorsAcrossRanks(
      group, input.dataset, train, [&](int) { return op_options; }, spec.build.mesh_read, input.cache, report,
      "the matcher's operators"));
  const int64_t misses_before = input.cache.stats().misses;
  std::vector<MatcherTrainingShape> shapes;
  shapes.reserve(train.size());
  Json categories = Json::object();
  const absl::Status prepared = [&]() -> absl::Status {
    for (size_t i = 0; i < train.size(); ++i) {
      const DatasetShape& info = input.dataset.shapes[train[i]];
      if (group == nullptr) MESHAE_RETURN_IF_ERROR(report(static_cast<int64_t>(i) + 1, train.size(), info.name));
      MESHAE_ASSIGN_OR_RETURN(const TriMesh mesh, load(train[i]));
      absl::StatusOr<std::shared_ptr<const MeshOperators>> ops = input.cache.GetOrCompute(mesh, op_options);
      if (!ops.ok()) return Annotate(ops.status(), info.name);
      absl::StatusOr<MatcherShape> shape = PrepareMatcherShape(mesh, **ops, spec.matcher);
      if (!shape.ok()) return Annotate(shape.status(), info.name);
      shapes.push_back({info.name, info.category, *std::move(shape)});
      categories[info.category] = categories.value(info.category, 0) + 1;
    }
    return absl::OkStatus();
  }();
  // Every rank's verdict, so that one rank's failure here does not leave the others waiting in the training.
  MESHAE_RETURN_IF_ERROR(distributed::AllRanksOk(group, prepared, "preparing the matcher's shapes"));
  distributed::WarnIfOperatorsRecomputed(group, input.cache.stats().misses - misses_before,
                                         input.cache.options().disk_directory, "the matcher's shapes");
  TrainedModel out;
  out.matcher = matcher;
  MatcherTrainingOptions training_options = spec.matcher_training;
  training_options.parallel = spec.parallel;
  MESHAE_ASSIGN_OR_RETURN(out.training, TrainMatcher(LearnedMatcherAccess::Network(*matcher), shapes, training_options,
                                                     TrainingStageProgress(input.progress)));
  Json config = Json::parse(matcher->ConfigJson());
  Json training = {{"dataset", spec.dataset_label},
                   {"split", spec.split},
                   {"shapes", shapes.size()},
                   {"categories", categories},
                   {"labels_read", false},
                   {"options", Json::parse(MatcherTrainingOptionsJson(spec.matcher_training))},
                   {"epoch_losses", out.training.epoch_losses},
                   {"epochs_run", out.training.epochs_run},
                   {"resumed_from_epoch", out.training.resumed_from_epoch},
                   {"training_seconds", out.training.seconds},
                   {"seconds_per_step", out.training.seconds_per_step},
                   {"seconds", out.training.seconds},
                   {"world_size", out.training.world_size},
                   {"groups_per_step", out.training.items_per_step}};
  if (out.training.world_size > 1) training["communication_seconds"] = out.training.communication_seconds;
  Json metrics = Json::object();
  if (!out.training.epoch_losses.empty()) metrics["final_training_loss"] = out.training.epoch_losses.back();
  out.write_files = [matcher](const std::string& dir) -> absl::Status {
    return WriteFileAtomically(absl::StrCat(dir, "/", kMatcherWeightsFile), matcher->SerializeWeights());
  };
  out.manifest.config_json = config.dump();
  out.manifest.training_json = training.dump();
  out.manifest.metrics_json = metrics.dump();
  return out;
}

absl::StatusOr<std::shared_ptr<const LearnedMatcher>> LoadMatcherKind(const StoredModel& stored) {
  if (stored.manifest.kind != "matcher") {
    return absl::FailedPreconditionError(absl::StrCat(stored.directory, " is a ", stored.manifest.kind,
                                                      " model, not a matcher"));
  }
  const std::string path = absl::StrCat(stored.directory, "/", kMatcherWeightsFile);
  absl::StatusOr<std::string> bytes = ReadListedModelFile(stored, kMatcherWeightsFile, kMaxMatcherWeightsBytes);
  if (!bytes.ok()) return Annotate(bytes.status(), path);
  absl::StatusOr<std::shared_ptr<LearnedMatcher>> matcher = LearnedMatcher::Load(stored.manifest.config_json, *bytes);
  if (!matcher.ok()) return Annotate(matcher.status(), path);
  return std::shared_ptr<const LearnedMatcher>(*std::move(matcher));
}

absl::Status EmbedMatcher(std::shared_ptr<const LearnedMatcher> matcher, TrainedModel& trained) {
  Json config = Json::parse(trained.manifest.config_json, nullptr, false);
  if (!config.is_object()) return absl::InternalError("trained model's config is not a JSON object");
  config["matcher"] = Json::parse(matcher->ConfigJson());
  trained.manifest.config_json = config.dump();
  ModelStore::FileWriter kind_files = std::move(trained.write_files);
  trained.write_files = [kind_files, matcher](const std::string& dir) -> absl::Status {
    if (kind_files) MESHAE_RETURN_IF_ERROR(kind_files(dir));
    return WriteFileAtomically(absl::StrCat(dir, "/", kMatcherWeightsFile), matcher->SerializeWeights());
  };
  return absl::OkStatus();
}

absl::StatusOr<std::shared_ptr<const LearnedMatcher>> LoadEmbeddedMatcher(const StoredModel& stored) {
  const Json config = Json::parse(stored.manifest.config_json, nullptr, false);
  if (!config.is_object() || !config.contains("matcher")) return std::shared_ptr<const LearnedMatcher>();
  if (!config.at("matcher").is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(stored.directory, ": config matcher must be an object"));
  }
  const std::string path = absl::StrCat(stored.directory, "/", kMatcherWeightsFile);
  absl::StatusOr<std::string> bytes = ReadListedModelFile(stored, kMatcherWeightsFile, kMaxMatcherWeightsBytes);
  if (!bytes.ok()) return Annotate(bytes.status(), path);
  absl::StatusOr<std::shared_ptr<LearnedMatcher>> matcher = LearnedMatcher::Load(config.at("matcher").dump(), *bytes);
  if (!matcher.ok()) return Annotate(matcher.status(), path);
  return std::shared_ptr<const LearnedMatcher>(*std::move(matcher));
}

}  // namespace meshae
