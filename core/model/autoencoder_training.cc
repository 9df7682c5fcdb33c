#include "core/model/autoencoder_training.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numeric>
#include <random>

#include <spdlog/spdlog.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/common/status_macros.h"
#include "core/common/timer.h"
#include "core/distributed/data_parallel.h"
#include "core/distributed/step_shard.h"
#include "core/model/autoencoder_model_internal.h"
#include "core/nn/diffusion_net.h"
#include "core/nn/reconstruction_loss.h"
#include "core/nn/row_rotation.h"
#include "core/nn/torch_runtime.h"
#include "core/nn/training_checkpoint.h"
#include "core/nn/weight_average.h"

namespace meshae {
namespace {

// An example as tensors, built once before the first epoch.
struct ExampleTensors {
  nn::OperatorTensors ops;
  torch::Tensor xyz, pool, target;
  int template_index = 0;
};

absl::StatusOr<std::vector<ExampleTensors>> ToTensors(const AutoencoderModel& model,
                                                      const std::vector<AutoencoderExample>& examples) {
  const AutoencoderModel::Impl& impl = model.impl();
  const SavedBasis& basis = *impl.basis;
  std::vector<ExampleTensors> out;
  out.reserve(examples.size());
  for (const AutoencoderExample& e : examples) {
    const std::string where = absl::StrCat("example ", e.name);
    if (e.ops == nullptr) return absl::InvalidArgumentError(absl::StrCat(where, ": no operators"));
    if (e.template_index < 0 || e.template_index >= static_cast<int>(basis.templates.size())) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": template index ", e.template_index, " out of range"));
    }
    const int64_t template_vertices = basis.templates[e.template_index].mesh.V.rows();
    if (e.target.rows() != template_vertices) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": target has ", e.target.rows(),
                                                     " rows, the template ", template_vertices));
    }
    if (e.xyz.rows() != e.ops->num_vertices()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": ", e.xyz.rows(), " vertices but operators for ",
                                                     e.ops->num_vertices()));
    }
    if (!e.xyz.allFinite() || !e.target.allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": non-finite coordinates"));
    }
    ExampleTensors t;
    absl::StatusOr<nn::OperatorTensors> ops = nn::ToOperatorTensors(*e.ops, impl.config.k_eig);
    if (!ops.ok()) return Annotate(ops.status(), where);
    t.ops = *std::move(ops);
    absl::StatusOr<torch::Tensor> pool = impl.PoolingMatrix(*e.ops, e.Ytilde);
    if (!pool.ok()) return Annotate(pool.status(), where);
    t.pool = *std::move(pool);
    t.xyz = nn::ToTensor(Eigen::MatrixXd(e.xyz));
    t.target = nn::ToTensor(Eigen::MatrixXd(e.target));
    t.template_index = e.template_index;
    out.push_back(std::move(t));
  }
  return out;
}

double LearningRate(const AutoencoderTrainingOptions& o, int epoch) {
  if (o.lr_step_epochs <= 0) return o.learning_rate;
  return o.learning_rate * std::pow(o.lr_gamma, (epoch - 1) / o.lr_step_epochs);
}

}  // namespace

absl::Status CheckAutoencoderTrainingOptions(const AutoencoderTrainingOptions& o) {
  if (o.epochs < 1 || o.epochs > kMaxTrainingEpochs) {
    return absl::InvalidArgumentError(
        absl::StrCat("epochs: need 1 <= epochs <= ", kMaxTrainingEpochs, ", got ", o.epochs));
  }
  if (!(o.learning_rate > 0) || !std::isfinite(o.learning_rate)) {
    return absl::InvalidArgumentError(absl::StrCat("learning_rate: must be finite and > 0, got ", o.learning_rate));
  }
  if (!(o.beta1 >= 0 && o.beta1 < 1 && o.beta2 >= 0 && o.beta2 < 1)) {
    return absl::InvalidArgumentError("Adam betas must be in [0, 1)");
  }
  if (o.lr_step_epochs < 0) {
    return absl::InvalidArgumentError(absl::StrCat("lr_step_epochs: must be >= 0, got ", o.lr_step_epochs));
  }
  if (!(o.lr_gamma > 0) || !std::isfinite(o.lr_gamma)) {
    return absl::InvalidArgumentError(absl::StrCat("lr_gamma: must be finite and > 0, got ", o.lr_gamma));
  }
  if (!(o.distance_loss_weight >= 0) || !std::isfinite(o.distance_loss_weight)) {
    return absl::InvalidArgumentError(
        absl::StrCat("distance_loss_weight: must be finite and >= 0, got ", o.distance_loss_weight));
  }
  if (o.distance_loss_max_vertices < 2) {
    return absl::InvalidArgumentError("distance_loss_max_vertices: need at least 2");
  }
  if (o.checkpoint_every < 1) return absl::InvalidArgumentError("checkpoint_every: must be >= 1");
  if (o.threads < 0) return absl::InvalidArgumentError(absl::StrCat("threads: must be >= 0, got ", o.threads));
  if (o.augment_rotation_axis < -1 || o.augment_rotation_axis > 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("augment_rotation_axis must be 0, 1, 2 (x, y, z) or -1 (off), got ", o.augment_rotation_axis));
  }
  if (!(o.augment_scale >= 0 && o.augment_scale <= 1)) {
    return absl::InvalidArgumentError(absl::StrCat("augment_scale must be in [0, 1], got ", o.augment_scale));
  }
  if (!(o.weight_average_decay >= 0 && o.weight_average_decay < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("weight_average_decay must be in [0, 1), got ", o.weight_average_decay));
  }
  if (o.resume && o.checkpoint_dir.empty()) return absl::InvalidArgumentError("resume needs a checkpoint directory");
  if (o.batch_size < 1 || o.batch_size > kMaxBatchSize) {
    return absl::InvalidArgumentError(
        absl::StrCat("batch_size: need 1 <= batch_size <= ", kMaxBatchSize, ", got ", o.batch_size));
  }
  return absl::OkStatus();
}


nn::ReconstructionLossOptions LossOptionsOf(const AutoencoderTrainingOptions& options) {
  nn::ReconstructionLossOptions loss;
  loss.distance_weight = options.distance_loss_weight;
  loss.form = options.distance_loss_form;
  loss.reduction = options.loss_reduction;
  loss.max_vertices = options.distance_loss_max_vertices;
  return loss;
}

absl::StatusOr<double> AutoencoderLoss(const AutoencoderModel& model, const AutoencoderExample& example,
                                       const nn::ReconstructionLossOptions& loss) {
  MESHAE_ASSIGN_OR_RETURN(std::vector<ExampleTensors> tensors, ToTensors(model, {example}));
  torch::NoGradGuard no_grad;
  AutoencoderModel::Impl& impl = model.impl();
  const ExampleTensors& t = tensors.front();
  const torch::Tensor z = impl.network->Encode(t.xyz, t.ops, t.pool);
  const torch::Tensor predicted = impl.network->Decode(z, impl.templates[t.template_index]);
  nn::ReconstructionLossOptions every_vertex = loss;
  every_vertex.max_vertices = std::numeric_limits<int>::max();
  return nn::ReconstructionLoss(predicted, t.target, every_vertex, nullptr).item<double>();
}

absl::StatusOr<TrainingReport> TrainAutoencoder(AutoencoderModel& model,
                                                const std::vector<AutoencoderExample>& examples,
                                                const AutoencoderTrainingOptions& options,
                                                const TrainingProgressCallback& progress) {
  MESHAE_RETURN_IF_ERROR(CheckAutoencoderTrainingOptions(options));
  if (examples.empty()) return absl::InvalidArgumentError("no training examples");
  if (options.threads > 0) nn::ConfigureTorchThreads(options.threads);
  const nn::ScopedMatmulPrecision precision(options.matmul_precision);  // this thread, this run
  MESHAE_ASSIGN_OR_RETURN(const std::vector<ExampleTensors> data, ToTensors(model, examples));
  AutoencoderModel::Impl& impl = model.impl();
  if (options.matmul_precision == nn::MatmulPrecision::kBFloat16) {
    for (nn::TemplateTensors& t : impl.templates) nn::AddBFloat16Copies(t.ops);
  }
  nn::MeshAutoencoder& network = impl.network;
  const nn::ReconstructionLossOptions loss_options = LossOptionsOf(options);

  torch::optim::Adam optimizer(network->parameters(), torch::optim::AdamOptions(options.learning_rate)
                                                          .betas({options.beta1, options.beta2}));
  std::unique_ptr<nn::WeightAverage> average;
  if (options.weight_average_decay > 0) {
    average = std::make_unique<nn::WeightAverage>(network->parameters(), options.weight_average_decay);
  }
  distributed::DataParallelGroup* const group = options.parallel.get();
  const int world = group != nullptr ? group->world_size() : 1;
  const int rank = group != nullptr ? group->rank() : 0;
  const bool writes_checkpoints = !options.checkpoint_dir.empty() && rank == 0;
  TrainingReport report;
  report.world_size = world;
  report.items_per_step = static_cast<int64_t>(options.batch_size) * world;
  int start_epoch = 1;
  absl::Status created;
  if (writes_checkpoints) {
    std::error_code ec;
    std::filesystem::create_directories(options.checkpoint_dir, ec);
    if (ec) created = absl::InternalError(absl::StrCat("cannot create ", options.checkpoint_dir, ": ", ec.message()));
  }
  // Rank 0's failure here stops every rank (not only rank 0, leaving the others waiting for it).
  MESHAE_RETURN_IF_ERROR(distributed::AllRanksOk(group, created, "creating the checkpoint directory"));
  if (group != nullptr) {
    // Every rank must train the same examples the same way with the same network.
    const std::string settings = absl::StrCat(
        examples.size(), " examples; batch ", options.batch_size, ", epochs ", options.epochs, ", seed ", options.seed,
        ", lr ", options.learning_rate, " x ", options.lr_gamma, " every ", options.lr_step_epochs, ", betas ",
        options.beta1, " ", options.beta2, ", distance ", options.distance_loss_weight, " ",
        nn::DistanceLossFormName(options.distance_loss_form), " ", nn::LossReductionName(options.loss_reduction), " ",
        options.distance_loss_max_vertices, ", augment ", options.augment_rotation_axis, " ", options.augment_scale,
        ", average ", options.weight_average_decay, ", precision ",
        std::string(nn::MatmulPrecisionName(options.matmul_precision)));
    std::vector<std::string> names;
    for (const AutoencoderExample& e : examples) names.push_back(e.name);
    MESHAE_RETURN_IF_ERROR(distributed::AgreeOnTraining(group, "autoencoder-training", settings, *network, names,
                                                        "training examples and options"));
  }
  if (options.resume) {
    // Every rank resumes from rank 0's checkpoint, so weights, Adam state and average agree.
    MESHAE_ASSIGN_OR_RETURN(const int done, distributed::LoadCheckpointOnEveryRank(group, options.checkpoint_dir, *network,
                                                                                  optimizer, average.get()));
    report.resumed_from_epoch = done;
    start_epoch = done + 1;
    if (done > 0) spdlog::info("training: resumed after epoch {} from {}", done, options.checkpoint_dir);
  }
  if (group != nullptr) {
    MESHAE_RETURN_IF_ERROR(distributed::BroadcastModule(group, *network, "broadcasting the initial weights"));
    if (average && start_epoch == 1) average->Reset();  // a fresh average starts from the broadcast weights
  }
  const double communication_before = group != nullptr ? group->communication_seconds() : 0;

  const int64_t steps_per_epoch = distributed::StepsPerEpoch(static_cast<int64_t>(data.size()), options.batch_size, world);
  const int64_t total_steps = steps_per_epoch * std::max(0, options.epochs - start_epoch + 1);
  TrainingLoop loop(options.epochs, total_steps, progress);
  const std::vector<torch::Tensor> parameters = network->parameters();
  // After resume and broadcast: the hooks go on the final parameter tensors.
  distributed::GradientExchange exchange(group, parameters);
  nn::ClampDiffusionTimes(*network);
  network->train();
  absl::Status stopped;
  for (int epoch = start_epoch; epoch <= options.epochs && stopped.ok(); ++epoch) {
    const double lr = LearningRate(options, epoch);
    loop.StartEpoch(epoch, lr);
    for (auto& param_group : optimizer.param_groups()) {
      static_cast<torch::optim::AdamOptions&>(param_group.options()).lr(lr);
    }
    // The epoch's order derives from (seed, epoch) and each example's randomness from its position in it
    // (distributed::ItemSeed): a resumed run repeats the epochs it replaces, and the rank layout changes nothing.
    std::mt19937_64 shuffler(options.seed * 7919 + epoch);
    std::vector<int64_t> order(data.size());
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), shuffler);
    for (int64_t step = 0; step < steps_per_epoch && stopped.ok(); ++step) {
      const distributed::StepShard shard =
          distributed::ShardOfStep(static_cast<int64_t>(data.size()), options.batch_size, world, rank, step);
      std::string last_example;
      std::vector<double> loss_sum{0.0};
      absl::Status step_status;
      try {
        optimizer.zero_grad();
        for (int64_t position = shard.begin; position < shard.end; ++position) {
          const int64_t i = order[position];
          const ExampleTensors& t = data[i];
          last_example = examples[i].name;
          const uint64_t item_seed = distributed::ItemSeed(options.seed, epoch, position);
          torch::manual_seed(item_seed);  // dropout
          std::mt19937_64 generator(item_seed);
          torch::Tensor xyz = t.xyz, target = t.target;
          if (options.augment_rotation_axis >= 0) {
            const double angle = std::uniform_real_distribution<double>(0, 2 * M_PI)(generator);
            const torch::Tensor r = nn::RowRotation(options.augment_rotation_axis, angle, xyz.options());
            xyz = torch::mm(xyz, r);  // both are centred (area-normalised frame): turned about the centre
            target = torch::mm(target, r);
          }
          if (options.augment_scale > 0) {
            const std::array<double, 3> f = RandomStretch(options.augment_scale, generator);
            const torch::Tensor stretch = torch::tensor({f[0], f[1], f[2]}, xyz.options());
            xyz = xyz * stretch;  // about the centre, as the rotation
            target = target * stretch;
          }
          const torch::Tensor z = network->Encode(xyz, t.ops, t.pool);
          const torch::Tensor predicted = network->Decode(z, impl.templates[t.template_index]);
          const torch::Tensor loss = nn::ReconstructionLoss(predicted, target, loss_options, &generator);
          // The step's gradient is the mean over all of its examples, on every rank together.
          if (position + 1 == shard.end) exchange.ArmLastBackward();  // its gradients leave during it
          (loss / static_cast<double>(shard.step_items)).backward();
          loss_sum[0] += loss.item<double>();
        }
      } catch (const c10::Error& e) {
        step_status =
            absl::InternalError(absl::StrCat("training step on ", last_example, ": ", e.what_without_backtrace()));
      }
      // Every rank joins the sum even after a failed step, so that all of them stop with its reason.
      if (absl::Status s = exchange.Finish(loss_sum, step_status,
                                                     absl::StrCat("gradient sum of epoch ", epoch, " step ", step + 1));
          !s.ok()) {
        stopped = s;
        break;
      }
      try {
        optimizer.step();
        nn::ClampDiffusionTimes(*network);  // on every rank, whether or not it ran a forward this step
        if (average) average->Update();
      } catch (const c10::Error& e) {
        stopped = absl::InternalError(absl::StrCat("optimiser step: ", e.what_without_backtrace()));
        if (group != nullptr) group->RecordFailure(stopped);  // the others' next collective names it
        break;
      }
      const double loss_value = loss_sum[0] / static_cast<double>(std::max<int64_t>(1, shard.step_items));
      if (absl::Status s = loop.RecordStep(loss_value, absl::StrCat("training on ", last_example.empty() ? "a batch" : last_example));
          !s.ok()) {
        stopped = s;
        if (group != nullptr) group->RecordFailure(stopped);  // rank 0's progress callback stopped it, say
        break;
      }
    }
    if (!stopped.ok()) break;
    loop.EndEpoch(report);
    if (!options.checkpoint_dir.empty() && (epoch % options.checkpoint_every == 0 || epoch == options.epochs)) {
      const absl::Status saved =
          writes_checkpoints ? nn::SaveTrainingCheckpoint(options.checkpoint_dir, *network, optimizer, average.get(), epoch)
                             : absl::OkStatus();
      stopped = distributed::AllRanksOk(group, saved, absl::StrCat("the checkpoint of epoch ", epoch));
    }
  }
  if (group != nullptr) {
    report.communication_seconds = group->communication_seconds() - communication_before;
    spdlog::info("rank {}: gradient exchange in {} buckets, {} bucket sums started during backward", rank,
                 exchange.bucket_count(), exchange.buckets_started_in_backward());
  }
  network->eval();
  MESHAE_RETURN_IF_ERROR(stopped);
  if (average) average->CopyInto();  // the published weights are the average (the checkpoint keeps both)
  loop.Finish(report);
  return report;
}

std::array<double, 3> RandomStretch(double s, std::mt19937_64& generator) {
  const double log_max = std::log1p(s);
  std::uniform_real_distribution<double> log_factor(-log_max, log_max);
  std::array<double, 3> factors;
  for (double& f : factors) f = s > 0 ? std::exp(log_factor(generator)) : 1.0;
  return factors;
}

absl::StatusOr<int> ParseRotationAxis(std::string_view name) {
  if (name.empty()) return -1;
  if (name == "x" || name == "y" || name == "z") return name[0] - 'x';
  return absl::InvalidArgumentError(absl::StrCat("rotation axis '", std::string(name.substr(0, 16)), name.size() > 16 ? "...'" : "'",
                                                 ": expected x, y, z or empty (off)"));
}

}  // namespace meshae
