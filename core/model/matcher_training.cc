#include "core/model/matcher_training.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <numeric>

#include <spdlog/spdlog.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/common/status_macros.h"
#include "core/common/timer.h"
#include "core/distributed/data_parallel.h"
#include "core/distributed/step_shard.h"
#include "core/model/autoencoder_training.h"
#include "core/nn/diffusion_net.h"
#include "core/nn/row_rotation.h"
#include "core/nn/torch_runtime.h"
#include "core/nn/training_checkpoint.h"

namespace meshae {

absl::Status CheckMatcherTrainingOptions(const MatcherTrainingOptions& o) {
  if (o.epochs < 1 || o.epochs > kMaxTrainingEpochs) {
    return absl::InvalidArgumentError(
        absl::StrCat("epochs: need 1 <= epochs <= ", kMaxTrainingEpochs, ", got ", o.epochs));
  }
  if (o.shapes_per_step < 2 || o.shapes_per_step > 16) {
    return absl::InvalidArgumentError(absl::StrCat("shapes_per_step: need 2..16, got ", o.shapes_per_step));
  }
  if (!(o.learning_rate > 0) || !std::isfinite(o.learning_rate)) {
    return absl::InvalidArgumentError(absl::StrCat("learning_rate: must be finite and > 0, got ", o.learning_rate));
  }
  if (o.lr_step_epochs < 0) {
    return absl::InvalidArgumentError(absl::StrCat("lr_step_epochs: must be >= 0, got ", o.lr_step_epochs));
  }
  if (!(o.lr_gamma > 0) || !std::isfinite(o.lr_gamma)) {
    return absl::InvalidArgumentError(absl::StrCat("lr_gamma: must be finite and > 0, got ", o.lr_gamma));
  }
  if (!(o.gradient_clip >= 0) || !std::isfinite(o.gradient_clip)) {
    return absl::InvalidArgumentError(absl::StrCat("gradient_clip: must be finite and >= 0, got ", o.gradient_clip));
  }
  MESHAE_RETURN_IF_ERROR(CheckMatcherLossOptions(o.loss));
  if (o.checkpoint_every < 1) return absl::InvalidArgumentError("checkpoint_every: must be >= 1");
  if (o.threads < 0) return absl::InvalidArgumentError(absl::StrCat("threads: must be >= 0, got ", o.threads));
  if (o.resume && o.checkpoint_dir.empty()) return absl::InvalidArgumentError("resume needs a checkpoint directory");
  if (o.augment_rotation_axis < -1 || o.augment_rotation_axis > 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("augment_rotation_axis must be 0, 1, 2 (x, y, z) or -1 (off), got ", o.augment_rotation_axis));
  }
  if (o.groups_per_step < 1 || o.groups_per_step > kMaxBatchSize) {
    return absl::InvalidArgumentError(
        absl::StrCat("groups_per_step: need 1 <= groups_per_step <= ", kMaxBatchSize, ", got ", o.groups_per_step));
  }
  return absl::OkStatus();
}

std::vector<std::vector<int>> MatcherEpochGroups(const std::vector<std::string>& categories, int shapes_per_step,
                                                 std::mt19937_64& generator) {
  std::map<std::string, std::vector<int>> by_category;  // ordered: the groups do not depend on hashing
  for (int i = 0; i < static_cast<int>(categories.size()); ++i) by_category[categories[i]].push_back(i);
  std::vector<std::vector<int>> groups;
  for (auto& [category, members] : by_category) {
    if (members.size() < 2) continue;
    std::shuffle(members.begin(), members.end(), generator);
    for (size_t start = 0; start < members.size(); start += shapes_per_step) {
      const size_t end = std::min(members.size(), start + shapes_per_step);
      std::vector<int> group(members.begin() + start, members.begin() + end);
      if (group.size() == 1) {
        std::uniform_int_distribution<size_t> pick(0, start - 1);  // start >= 2 here: another of the category
        group.push_back(members[pick(generator)]);
      }
      groups.push_back(std::move(group));
    }
  }
  std::shuffle(groups.begin(), groups.end(), generator);
  return groups;
}

namespace {

double LearningRate(const MatcherTrainingOptions& o, int epoch) {
  if (o.lr_step_epochs <= 0) return o.learning_rate;
  return o.learning_rate * std::pow(o.lr_gamma, (epoch - 1) / o.lr_step_epochs);
}

absl::Status CheckShapes(const MatcherNetwork& network, const std::vector<MatcherTrainingShape>& shapes) {
  const MatcherConfig& c = network->config();
  const int64_t channels = c.input == MatcherInput::kXyz ? 3 : c.wks_energies;
  for (const MatcherTrainingShape& s : shapes) {
    const MatcherShape& m = s.shape;
    if (!m.input.defined() || m.input.dim() != 2 || m.input.size(1) != channels ||
        m.input.size(0) != m.ops.num_vertices() || m.projection.size(0) != c.k || m.ops.k() != c.k_eig) {
      return absl::InvalidArgumentError(absl::StrCat("matcher training shape ", s.name,
                                                     " was not prepared for this network's configuration"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<TrainingReport> TrainMatcher(MatcherNetwork& network, const std::vector<MatcherTrainingShape>& shapes,
                                            const MatcherTrainingOptions& options,
                                            const TrainingProgressCallback& progress) {
  MESHAE_RETURN_IF_ERROR(CheckMatcherTrainingOptions(options));
  MESHAE_RETURN_IF_ERROR(CheckShapes(network, shapes));
  std::vector<std::string> categories;
  for (const MatcherTrainingShape& s : shapes) categories.push_back(s.category);
  {
    std::mt19937_64 probe(0);
    if (MatcherEpochGroups(categories, options.shapes_per_step, probe).empty()) {
      return absl::InvalidArgumentError("matcher training needs a category with at least two shapes");
    }
  }
  if (options.threads > 0) nn::ConfigureTorchThreads(options.threads);
  const nn::ScopedMatmulPrecision precision(options.matmul_precision);

  torch::optim::Adam optimizer(network->parameters(), torch::optim::AdamOptions(options.learning_rate));
  distributed::DataParallelGroup* const group = options.parallel.get();
  const int world = group != nullptr ? group->world_size() : 1;
  const int rank = group != nullptr ? group->rank() : 0;
  TrainingReport report;
  report.world_size = world;
  report.items_per_step = static_cast<int64_t>(options.groups_per_step) * world;
  int start_epoch = 1;
  absl::Status created;
  if (!options.checkpoint_dir.empty() && rank == 0) {
    std::error_code ec;
    std::filesystem::create_directories(options.checkpoint_dir, ec);
    if (ec) created = absl::InternalError(absl::StrCat("cannot create ", options.checkpoint_dir, ": ", ec.message()));
  }
  // Rank 0's failure here stops every rank (not only rank 0, leaving the others waiting for it).
  MESHAE_RETURN_IF_ERROR(distributed::AllRanksOk(group, created, "creating the checkpoint directory"));
  if (group != nullptr) {
    const std::string settings = absl::StrCat(
        shapes.size(), " shapes; groups ", options.groups_per_step, " of ", options.shapes_per_step, ", epochs ",
        options.epochs, ", seed ", options.seed, ", lr ", options.learning_rate, " x ", options.lr_gamma, " every ",
        options.lr_step_epochs, ", clip ", options.gradient_clip, ", coupling ", options.loss.coupling_weight, " ",
        options.loss.coupling_vertices, ", augment ", options.augment_rotation_axis, ", precision ",
        std::string(nn::MatmulPrecisionName(options.matmul_precision)));
    std::vector<std::string> names;
    for (const MatcherTrainingShape& s : shapes) names.push_back(s.name);
    MESHAE_RETURN_IF_ERROR(distributed::AgreeOnTraining(group, "matcher-training", settings, *network, names,
                                                        "matcher training shapes and options"));
  }
  if (options.resume) {
    // Every rank resumes from rank 0's checkpoint, so weights, Adam state and average agree.
    MESHAE_ASSIGN_OR_RETURN(const int done, distributed::LoadCheckpointOnEveryRank(group, options.checkpoint_dir, *network,
                                                                                  optimizer, nullptr));
    report.resumed_from_epoch = done;
    start_epoch = done + 1;
    if (done > 0) spdlog::info("matcher training: resumed after epoch {} from {}", done, options.checkpoint_dir);
  }
  if (group != nullptr) {
    MESHAE_RETURN_IF_ERROR(distributed::BroadcastModule(group, *network, "broadcasting the matcher's initial weights"));
  }
  const double communication_before = group != nullptr ? group->communication_seconds() : 0;

  // The number of groups is the same every epoch (it depends only on the category sizes).
  std::mt19937_64 counter(0);
  const int64_t groups_per_epoch =
      static_cast<int64_t>(MatcherEpochGroups(categories, options.shapes_per_step, counter).size());
  const int64_t steps_per_epoch = distributed::StepsPerEpoch(groups_per_epoch, options.groups_per_step, world);
  const int64_t total_steps = steps_per_epoch * std::max(0, options.epochs - start_epoch + 1);
  TrainingLoop loop(options.epochs, total_steps, progress);
  const std::vector<torch::Tensor> parameters = network->parameters();
  // After resume and broadcast: the hooks go on the final parameter tensors.
  distributed::GradientExchange exchange(group, parameters);
  const bool rotate = network->config().input == MatcherInput::kXyz && options.augment_rotation_axis >= 0;
  nn::ClampDiffusionTimes(*network);
  network->train();
  absl::Status stopped;
  for (int epoch = start_epoch; epoch <= options.epochs && stopped.ok(); ++epoch) {
    const double lr = LearningRate(options, epoch);
    loop.StartEpoch(epoch, lr);
    for (auto& param_group : optimizer.param_groups()) {
      static_cast<torch::optim::AdamOptions&>(param_group.options()).lr(lr);
    }
    // The epoch's groups derive from (seed, epoch), each group's randomness from its position among them
    // (distributed::ItemSeed): resumed runs repeat their epochs, and the rank layout changes nothing.
    std::mt19937_64 grouper(options.seed * 7919 + epoch);
    const std::vector<std::vector<int>> groups = MatcherEpochGroups(categories, options.shapes_per_step, grouper);
    for (int64_t step = 0; step < steps_per_epoch && stopped.ok(); ++step) {
      const distributed::StepShard shard =
          distributed::ShardOfStep(groups_per_epoch, options.groups_per_step, world, rank, step);
      std::vector<double> loss_sum{0.0};
      absl::Status step_status;
      int64_t position = shard.begin;
      try {
        optimizer.zero_grad();
        for (; position < shard.end; ++position) {
          const std::vector<int>& members_of_group = groups[position];
          const uint64_t item_seed = distributed::ItemSeed(options.seed, epoch, position);
          torch::manual_seed(item_seed);  // dropout
          std::mt19937_64 generator(item_seed);
          std::vector<const MatcherShape*> members;
          std::vector<MatcherShape> turned;  // xyz input with rotation augmentation: copies with turned inputs
          turned.reserve(members_of_group.size());
          for (int i : members_of_group) {
            if (!rotate) {
              members.push_back(&shapes[i].shape);
              continue;
            }
            const double angle = std::uniform_real_distribution<double>(0, 2 * M_PI)(generator);
            MatcherShape copy = shapes[i].shape;  // tensors are shared; only the input is replaced
            copy.input =
                torch::mm(copy.input, nn::RowRotation(options.augment_rotation_axis, angle, copy.input.options()));
            turned.push_back(std::move(copy));
            members.push_back(&turned.back());
          }
          const torch::Tensor loss = MatcherLoss(network, members, options.loss, &generator);
          if (position + 1 == shard.end) exchange.ArmLastBackward();  // its gradients leave during it
          (loss / static_cast<double>(shard.step_items)).backward();
          loss_sum[0] += loss.item<double>();
        }
      } catch (const c10::Error& e) {
        const std::string on = position < shard.end ? absl::StrCat(shapes[groups[position].front()].name, " and ",
                                                                    groups[position].size() - 1, " more")
                                                    : "an empty step";
        step_status =
            absl::InternalError(absl::StrCat("matcher training step on ", on, ": ", e.what_without_backtrace()));
      }
      if (absl::Status s = exchange.Finish(loss_sum, step_status,
                                                     absl::StrCat("matcher gradient sum of epoch ", epoch, " step ",
                                                                  step + 1));
          !s.ok()) {
        stopped = s;
        break;
      }
      try {
        // Clipping after the sum: every rank clips the same averaged gradient.
        if (options.gradient_clip > 0) torch::nn::utils::clip_grad_norm_(parameters, options.gradient_clip);
        optimizer.step();
        nn::ClampDiffusionTimes(*network);  // on every rank, whether or not it ran a forward this step
      } catch (const c10::Error& e) {
        stopped = absl::InternalError(absl::StrCat("matcher optimiser step: ", e.what_without_backtrace()));
        if (group != nullptr) group->RecordFailure(stopped);  // the others' next collective names it
        break;
      }
      const double loss_value = loss_sum[0] / static_cast<double>(std::max<int64_t>(1, shard.step_items));
      if (absl::Status s = loop.RecordStep(loss_value, "matcher training"); !s.ok()) {
        stopped = s;
        if (group != nullptr) group->RecordFailure(stopped);  // rank 0's progress callback stopped it, say
        break;
      }
    }
    if (!stopped.ok()) break;
    loop.EndEpoch(report);
    if (!options.checkpoint_dir.empty() && (epoch % options.checkpoint_every == 0 || epoch == options.epochs)) {
      const absl::Status saved =
          rank == 0 ? nn::SaveTrainingCheckpoint(options.checkpoint_dir, *network, optimizer, nullptr, epoch)
                    : absl::OkStatus();
      stopped = distributed::AllRanksOk(group, saved, absl::StrCat("the matcher checkpoint of epoch ", epoch));
    }
  }
  if (group != nullptr) {
    report.communication_seconds = group->communication_seconds() - communication_before;
    spdlog::info("rank {}: gradient exchange in {} buckets, {} bucket sums started during backward", rank,
                 exchange.bucket_count(), exchange.buckets_started_in_backward());
  }
  network->eval();
  MESHAE_RETURN_IF_ERROR(stopped);
  loop.Finish(report);
  return report;
}

}  // namespace meshae
