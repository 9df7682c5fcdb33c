// meshae-lab train --dataset DIR --split NAME --maps gt|axiomatic|learned --model autoencoder|linear|global-pooling|matcher
// [--epochs N]
// --out MODEL_DIR [--resume] [--checkpoint-every N] [...]: trains a model offline exactly as the server's Train
// does (the same ResolveTraining and TrainModel, core/service/training_request.h and model_trainer.h) and writes
// it as a model directory with a store version's layout (manifest.json, basis/, weights.bin); copy it to
// <store>/<name>/<version>/ to serve it.
//
// --maps learned without --matcher DIR is the unsupervised pipeline: a matcher is trained first on the same shapes
// (--matcher-* flags), the basis is built on its maps, the model trained on them (with the distance loss,
// lambda 10 by default) and written with its matcher inside, so that it encodes new meshes through it.
//
// Data-parallel (docs/design.md section 14): start one process per rank with --world-size N --rank R --master
// HOST:PORT (or the launchers' WORLD_SIZE, RANK, MASTER_ADDR, MASTER_PORT); each trains its share of every step
// (--batch examples on each rank) and rank 0 writes the checkpoints and the model (and, with --resume, sends its
// checkpoint to the others).
//
// Training state lives next to the output: MODEL_DIR.checkpoints/ (a checkpoint every N epochs; --resume
// continues from it) and MODEL_DIR.operators/ (the operator cache's disk tier: every training mesh is
// eigensolved once, ever, and a resumed or repeated run reads them back).
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>

#include <nlohmann/json.hpp>

#include "core/common/timer.h"
#include "core/data/dataset.h"
#include "core/distributed/data_parallel.h"
#include "core/distributed/rendezvous.h"
#include "core/nn/torch_runtime.h"
#include "core/common/status_macros.h"
#include "core/service/model_kinds.h"
#include "core/service/model_trainer.h"
#include "core/service/training_request.h"
#include "core/spectral/operator_cache.h"
#include "core/store/model_store.h"
#include "tools/lab/basis_settings.h"
#include "tools/lab/commands.h"
#include "tools/lab/lab_output.h"
#include "tools/lab/model_settings.h"

namespace meshae::lab {
namespace {

struct TrainOptions {
  std::string dataset_path;
  std::string model = "autoencoder";  // autoencoder | linear | global-pooling
  std::string out_dir;
  std::string name;                   // manifest name; default: the output directory's base name
  std::string detail = "none";
  std::string checkpoint_dir, operator_cache_dir;
  std::string publish_store;          // also publish the model as the next version in this store
  int latent_features = 0;            // 0: the dataset's default (x k2 for global pooling)
  int torch_threads = 1;  // one per process: more oversubscribes a 2-core machine (docs/benchmarks.md)
  bool json = false;
  bool k1_given = false, k2_given = false;
  AutoencoderConfig network;
  AutoencoderTrainingOptions training;
  double distance_weight = -1;        // -1: 0 with ground-truth maps, 10 otherwise (docs/design.md section 7)
  std::string augment_rotation;       // "", x, y or z
  std::string distance_form = "squared", loss_reduction = "mean";
  BasisFlags basis;  // --maps empty: gt when the dataset has ground truth, else axiomatic
  // --model matcher: the matcher's network and training (--epochs, --lr, --lr-step, --lr-gamma, --seed,
  // --width, --blocks and the checkpoint flags apply to it too when given).
  MatcherConfig matcher;
  MatcherTrainingOptions matcher_training;
  std::string matcher_input = "wks";
  // --maps learned without --matcher (the matcher trained first): its epochs, decay step and augmentation.
  int matcher_epochs = 0, matcher_lr_step = 0;
  std::string matcher_augment_rotation;
  bool epochs_given = false, lr_given = false, lr_step_given = false, lr_gamma_given = false;
  bool width_given = false, blocks_given = false;
  // Data-parallel: unset (-1 / empty / 0) falls back to the environment (core/distributed/rendezvous.h).
  int world_size = -1, rank = -1;
  std::string master;
  double collective_timeout = 0;
};

absl::StatusOr<distributed::RendezvousOptions> Rendezvous(const TrainOptions& o) {
  distributed::RendezvousFlags flags;
  if (o.world_size >= 0) flags.world_size = o.world_size;
  if (o.rank >= 0) flags.rank = o.rank;
  if (!o.master.empty()) flags.master = o.master;
  if (o.collective_timeout > 0) flags.timeout_seconds = o.collective_timeout;
  return distributed::ResolveRendezvous(flags);
}

std::string DefaultName(const std::string& out_dir) {
  std::string base = std::filesystem::path(out_dir).lexically_normal().filename().string();
  if (base.empty()) base = std::filesystem::path(out_dir).lexically_normal().parent_path().filename().string();
  return CheckModelName(base).ok() ? base : "model";
}

// The flags as the request both front ends resolve (core/service/training_request.h): what was not given stays
// unset and takes the dataset's default there.
absl::StatusOr<TrainingRequest> MakeRequest(const TrainOptions& o) {
  TrainingRequest r;
  MESHAE_ASSIGN_OR_RETURN(r.kind, ParseModelKind(o.model));
  r.dataset_label = std::filesystem::path(o.dataset_path).lexically_normal().filename().string();
  r.split = o.basis.split;
  r.detail = o.detail;
  BasisFlags basis = o.basis;
  MESHAE_RETURN_IF_ERROR(LoadMatcherFlag(basis, /*trains_without=*/true));
  r.build = basis.build;
  if (o.k1_given) r.k1 = o.basis.build.k1;
  if (o.k2_given) r.k2 = o.basis.build.k2;
  if (!o.basis.maps.empty()) {
    MESHAE_ASSIGN_OR_RETURN(r.maps, ParsePointMapSource(o.basis.maps));
  }
  r.network = o.network;
  r.network.seed = o.training.seed;  // --seed seeds the weights too, as the Train RPC's seed does
  if (o.latent_features > 0) r.latent_features = o.latent_features;
  r.training = o.training;
  r.training.checkpoint_dir = o.checkpoint_dir.empty() ? o.out_dir + ".checkpoints" : o.checkpoint_dir;
  MESHAE_ASSIGN_OR_RETURN(r.training.augment_rotation_axis, ParseRotationAxis(o.augment_rotation));
  MESHAE_ASSIGN_OR_RETURN(r.training.distance_loss_form, nn::ParseDistanceLossForm(o.distance_form));
  MESHAE_ASSIGN_OR_RETURN(r.training.loss_reduction, nn::ParseLossReduction(o.loss_reduction));
  if (o.distance_weight >= 0) r.distance_loss_weight = o.distance_weight;
  r.basis_options_given = o.k1_given || o.k2_given || !o.basis.maps.empty();
  const bool matcher_kind = r.kind == ModelKind::kMatcher;
  if (matcher_kind || TrainsItsMatcher(r)) {
    // The matcher's settings: --matcher-* always; for the matcher kind the training flags are its own.
    r.matcher = o.matcher;
    r.matcher_training = o.matcher_training;
    r.matcher.seed = o.training.seed;
    r.matcher_training.seed = o.training.seed;
    r.matcher_training.matmul_precision = o.training.matmul_precision;
    if (o.matcher_input == "xyz") r.matcher.input = MatcherInput::kXyz;
    if (matcher_kind) {
      if (o.width_given) r.matcher.width = o.network.width;
      if (o.blocks_given) r.matcher.blocks = o.network.blocks;
      if (o.epochs_given) r.matcher_training.epochs = o.training.epochs;
      if (o.lr_given) r.matcher_training.learning_rate = o.training.learning_rate;
      if (o.lr_step_given) r.matcher_training.lr_step_epochs = o.training.lr_step_epochs;
      if (o.lr_gamma_given) r.matcher_training.lr_gamma = o.training.lr_gamma;
      r.matcher_training.checkpoint_dir = r.training.checkpoint_dir;
      r.matcher_training.resume = o.training.resume;
      r.matcher_training.checkpoint_every = 1;
      r.matcher_training.groups_per_step = o.training.batch_size;
      MESHAE_ASSIGN_OR_RETURN(r.matcher_training.augment_rotation_axis, ParseRotationAxis(o.augment_rotation));
      r.training = {};  // the autoencoder's options do not apply
    } else {
      // Trained first, checkpointed in <checkpoints>/matcher (core/service/model_trainer.h).
      if (o.matcher_epochs > 0) r.matcher_training.epochs = o.matcher_epochs;
      if (o.matcher_lr_step > 0) r.matcher_training.lr_step_epochs = o.matcher_lr_step;
      // --batch is the matcher stage's too, so that N ranks of batch B train the whole pipeline like one process
      // of batch N x B.
      r.matcher_training.groups_per_step = o.training.batch_size;
      MESHAE_ASSIGN_OR_RETURN(r.matcher_training.augment_rotation_axis,
                              ParseRotationAxis(o.matcher_augment_rotation));
    }
  }
  return r;
}

int RunTrain(TrainOptions o) {
  Stopwatch total;
  absl::StatusOr<TrainingRequest> request = MakeRequest(o);
  if (!request.ok()) return Fail(request.status());
  absl::StatusOr<distributed::RendezvousOptions> rendezvous = Rendezvous(o);
  if (!rendezvous.ok()) return Fail(rendezvous.status());
  const bool root = rendezvous->rank == 0;  // the rank that writes checkpoints and the model
  // Refuse an unrelated output directory before hours of training, not after (WriteModelDirectory checks again).
  if (root) {
    if (absl::Status s = CheckReplaceableModelDirectory(o.out_dir); !s.ok()) return Fail(s);
  }
  nn::ConfigureTorchThreads(o.torch_threads);
  nn::LogTorchRuntime();
  absl::StatusOr<Dataset> dataset = LoadDataset(o.dataset_path);
  if (!dataset.ok()) return Fail(dataset.status(), o.dataset_path);

  absl::StatusOr<ModelTrainingSpec> spec = ResolveTraining(*request, *dataset);
  if (!spec.ok()) return Fail(spec.status(), o.dataset_path);
  OperatorCacheOptions cache_options;
  cache_options.disk_directory = o.operator_cache_dir.empty() ? o.out_dir + ".operators" : o.operator_cache_dir;
  std::error_code ec;
  std::filesystem::create_directories(cache_options.disk_directory, ec);
  if (ec) return Fail(absl::InternalError(ec.message()), cache_options.disk_directory);
  OperatorCache cache(cache_options);

  std::shared_ptr<distributed::DataParallelGroup> group;
  if (rendezvous->distributed()) {
    std::fprintf(stderr, "rank %d of %d: joining the group at %s:%d\n", rendezvous->rank, rendezvous->world_size,
                 rendezvous->master_host.c_str(), rendezvous->master_port);
    absl::StatusOr<std::shared_ptr<distributed::DataParallelGroup>> joined =
        distributed::DataParallelGroup::Join(*rendezvous);
    if (!joined.ok()) return Fail(joined.status());
    group = *joined;
    spec->parallel = group;
  }
  // Progress from rank 0 only: the ranks step together, and N copies of one bar help nobody.
  absl::StatusOr<TrainedModel> trained =
      TrainModel(*dataset, *spec, cache, root ? StderrTrainingProgress() : ModelTrainingCallback());
  if (!trained.ok()) return Fail(trained.status(), o.dataset_path);
  if (!root) {
    nlohmann::json out = {{"rank", rendezvous->rank},
                          {"world_size", rendezvous->world_size},
                          {"wrote", nullptr},
                          {"epochs_run", trained->training.epochs_run},
                          {"seconds_per_step", trained->training.seconds_per_step},
                          {"communication_seconds", trained->training.communication_seconds},
                          {"seconds", {{"total", total.Seconds()}}}};
    if (o.json) std::cout << out.dump(2) << "\n";
    else std::cout << "rank " << rendezvous->rank << " of " << rendezvous->world_size << " done; rank 0 writes the model\n";
    return kExitOk;
  }
  trained->manifest.name = o.name.empty() ? DefaultName(o.out_dir) : o.name;
  trained->manifest.version = 1;
  absl::StatusOr<std::shared_ptr<const StoredModel>> written =
      WriteModelDirectory(o.out_dir, trained->manifest, trained->basis_or_null(), trained->write_files);
  if (!written.ok()) return Fail(written.status(), o.out_dir);

  nlohmann::json published = nullptr;
  if (!o.publish_store.empty()) {
    // The store's own publish: a fully written staging directory renamed into place under the store's lock, so a
    // serving replica's rescan sees the whole version or none of it.
    absl::StatusOr<std::unique_ptr<ModelStore>> store = ModelStore::Open(o.publish_store);
    if (!store.ok()) return Fail(store.status(), o.publish_store);
    absl::StatusOr<std::shared_ptr<const StoredModel>> version =
        (*store)->Publish(trained->manifest, trained->basis_or_null(), trained->write_files);
    if (!version.ok()) return Fail(version.status(), o.publish_store);
    published = {{"store", o.publish_store}, {"version", (*version)->manifest.version}, {"directory", (*version)->directory}};
  }

  nlohmann::json out = {{"out", o.out_dir},
                        {"published", published},
                        {"name", trained->manifest.name},
                        {"kind", std::string(ModelKindName(spec->kind))},
                        {"config", nlohmann::json::parse(trained->manifest.config_json)},
                        {"training", nlohmann::json::parse(trained->manifest.training_json)},
                        {"metrics", nlohmann::json::parse(trained->manifest.metrics_json)},
                        {"threads", nn::TorchThreads()},
                        {"seconds", {{"total", total.Seconds()}}}};
  if (o.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    std::cout << "wrote " << ModelKindName(spec->kind) << " model " << trained->manifest.name << " to " << o.out_dir << " in "
              << FormatDuration(total.Seconds());
    if ((trained->autoencoder != nullptr || trained->matcher != nullptr) && !trained->training.epoch_losses.empty()) {
      std::cout << " (" << trained->training.epochs_run << " epochs, final loss "
                << trained->training.epoch_losses.back() << ")";
    }
    std::cout << "\n";
  }
  return kExitOk;
}

}  // namespace

void RegisterTrainCommand(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<TrainOptions>();
  CLI::App* cmd = app.add_subcommand("train", "train a model (linear codec, autoencoder, global pooling) offline");
  cmd->add_option("--dataset", o->dataset_path, "dataset directory")->required();
  cmd->add_option("--model", o->model, "model kind: " + ModelKindNames() + " (default autoencoder)");
  cmd->add_option("--out", o->out_dir, "model directory to write (store version layout)")->required();
  cmd->add_option("--name", o->name, "model name in the manifest (default: the output directory's name)");
  cmd->add_option("--detail", o->detail, "linear codec decoder: none (default) or template")
      ->check(CLI::IsMember({"none", "template"}));
  cmd->add_option("--epochs", o->training.epochs, "training epochs (default 150)")
      ->check(CLI::Range(1, kMaxTrainingEpochs));
  cmd->add_option("--features", o->latent_features,
                  "latent features F (default: the dataset's, FAUST 22, GALLOP 40; global pooling: k2 x that)")
      ->check(CLI::Range(1, 65536));
  cmd->add_option("--width", o->network.width, "DiffusionNet width C (default 128)")->check(CLI::Range(1, 4096));
  cmd->add_option("--blocks", o->network.blocks, "DiffusionNet blocks per network (default 4)")->check(CLI::Range(1, 64));
  cmd->add_flag("--dropout", o->network.dropout, "dropout in the blocks' MLPs (off by default with gt maps)");
  cmd->add_option("--dropout-probability", o->network.dropout_probability,
                  "probability of each dropout layer, in [0, 1); turns --dropout on (default 0.5)")
      ->check(CLI::Range(0.0, 1.0))
      ->each([o](const std::string&) { o->network.dropout = true; });
  cmd->add_flag("--xyz-in-code", o->network.xyz_in_code,
               "make the last 3 of the F latent features the input's xyz, pooled like the rest (the linear codec's "
               "code), so the decoder always sees the linear reconstruction (default off, as in the paper)");
  cmd->add_option("--seed", o->training.seed, "seed of weights, shuffles and dropout (default 0)");
  cmd->add_option("--lr", o->training.learning_rate, "Adam learning rate (default 1e-3)");
  cmd->add_option("--lr-step", o->training.lr_step_epochs, "epochs between learning-rate decays (default 50)");
  cmd->add_option("--lr-gamma", o->training.lr_gamma, "learning-rate decay factor (default 0.7)");
  cmd->add_option("--distance-weight", o->distance_weight,
                  "lambda of the pairwise-distance loss (default 0 with gt maps, 10 otherwise)");
  cmd->add_option("--distance-form", o->distance_form,
                  "distances of the distance loss: squared (default, the paper's D_ij = |x_i - x_j|^2) or euclidean")
      ->check(CLI::IsMember({"squared", "euclidean"}));
  cmd->add_option("--loss-reduction", o->loss_reduction,
                  "reduce the loss terms by mean (default: per vertex and per pair) or sum (the paper's Frobenius "
                  "norms; lambda weighs the distances #V times more)")
      ->check(CLI::IsMember({"mean", "sum"}));
  cmd->add_option("--augment-rotation", o->augment_rotation,
                  "turn every training input and its target by a random angle about this axis (x, y or z; "
                  "default off, as in the paper)")
      ->check(CLI::IsMember({"x", "y", "z"}));
  cmd->add_option("--augment-scale", o->training.augment_scale,
                  "stretch every training input and its target along x, y, z by random factors in "
                  "[1/(1+S), 1+S] (default 0: off, as in the paper)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--weight-average", o->training.weight_average_decay,
                  "publish an exponential moving average of the weights with this decay per step, e.g. 0.999 "
                  "(default 0: off, the last weights)")
      ->check(CLI::Range(0.0, 0.999999));
  cmd->add_option("--checkpoint-every", o->training.checkpoint_every, "epochs between checkpoints (default 10)")
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--checkpoint-dir", o->checkpoint_dir, "checkpoint directory (default MODEL_DIR.checkpoints)");
  cmd->add_flag("--resume", o->training.resume, "continue from the checkpoint in the checkpoint directory");
  cmd->add_option("--publish", o->publish_store,
                  "also publish the model into this model store as the next version of --name (atomically; a "
                  "serving meshae-server on that store picks it up at its next rescan)");
  cmd->add_option("--operator-cache", o->operator_cache_dir, "operator cache directory (default MODEL_DIR.operators)");
  cmd->add_option("--torch-threads", o->torch_threads, "LibTorch intra-op threads (default 1; 0: all cores)")
      ->check(CLI::Range(0, 256));
  AddMatmulPrecisionOption(cmd, &o->training.matmul_precision);
  cmd->add_option("--batch", o->training.batch_size,
                  "examples per step (on each rank), gradients averaged (default 1, the paper's); --model matcher, "
                  "and the matcher trained first for --maps learned: shape groups per step")
      ->check(CLI::Range(1, kMaxBatchSize));
  cmd->add_option("--world-size", o->world_size,
                  "data-parallel: number of ranks (default: WORLD_SIZE, else 1)")
      ->check(CLI::Range(1, distributed::kMaxWorldSize));
  cmd->add_option("--rank", o->rank, "data-parallel: this process's rank, 0-based (default: RANK, else 0)")
      ->check(CLI::Range(0, distributed::kMaxWorldSize - 1));
  cmd->add_option("--master", o->master,
                  "data-parallel: HOST:PORT of rank 0's rendezvous (default: MASTER_ADDR:MASTER_PORT, else "
                  "127.0.0.1:29500)");
  cmd->add_option("--collective-timeout", o->collective_timeout,
                  "data-parallel: seconds any rank waits for the others before failing, naming the missing rank "
                  "(default 300)")
      ->check(CLI::Range(0.1, 86400.0));
  cmd->add_flag("--json", o->json, "print a JSON report");
  AddBasisFlags(cmd, o->basis);
  cmd->add_option("--shapes-per-step", o->matcher_training.shapes_per_step,
                  "matcher: shapes per step, every pair of them in the loss (default 4)")
      ->check(CLI::Range(2, 16));
  cmd->add_option("--gradient-clip", o->matcher_training.gradient_clip,
                  "matcher: largest gradient norm (default 1; 0: no clipping)")
      ->check(CLI::Range(0.0, 1e9));
  cmd->add_option("--coupling-weight", o->matcher_training.loss.coupling_weight,
                  "matcher: weight of the spatial-spectral coupling term of Cao et al. 2023 (default 0: off)")
      ->check(CLI::Range(0.0, 1e6));
  cmd->add_option("--coupling-vertices", o->matcher_training.loss.coupling_vertices,
                  "matcher: vertices per shape sampled for the coupling term (default 1000)")
      ->check(CLI::Range(2, 1000000));
  cmd->add_option("--matcher-input", o->matcher_input,
                  "matcher: per-vertex input, wks (default; intrinsic) or xyz (the authors' code; add "
                  "--augment-rotation)")
      ->check(CLI::IsMember({"wks", "xyz"}));
  cmd->add_option("--matcher-epochs", o->matcher_epochs,
                  "--maps learned without --matcher: epochs of the matcher trained first (default 60)")
      ->check(CLI::Range(1, kMaxTrainingEpochs));
  cmd->add_option("--matcher-lr-step", o->matcher_lr_step,
                  "--maps learned without --matcher: the matcher's epochs between learning-rate decays (default 20)")
      ->check(CLI::Range(1, kMaxTrainingEpochs));
  cmd->add_option("--matcher-augment-rotation", o->matcher_augment_rotation,
                  "--maps learned without --matcher, --matcher-input xyz: turn the matcher's inputs about this axis")
      ->check(CLI::IsMember({"x", "y", "z"}));
  cmd->add_option("--matcher-k", o->matcher.k, "matcher: eigenfunctions of its functional maps (default 50)")
      ->check(CLI::Range(1, 512));
  cmd->add_option("--matcher-mu", o->matcher.mu, "matcher: weight of the resolvent term of its solve (default 100)")
      ->check(CLI::Range(0.0, 1e9));
  cmd->add_option("--matcher-features", o->matcher.features, "matcher: output features per vertex (default 128)")
      ->check(CLI::Range(1, 4096));
  cmd->add_option("--matcher-width", o->matcher.width,
                  "--maps learned without --matcher: the matcher's DiffusionNet width (default 128; --model matcher: "
                  "--width)")
      ->check(CLI::Range(1, 4096));
  cmd->add_option("--matcher-blocks", o->matcher.blocks,
                  "--maps learned without --matcher: the matcher's DiffusionNet blocks (default 4; --model matcher: "
                  "--blocks)")
      ->check(CLI::Range(1, 64));
  cmd->add_option("--matcher-dropout", o->matcher.dropout_probability,
                  "matcher: dropout probability in training (default 0.5; 0: off)")
      ->check(CLI::Range(0.0, 0.99))
      ->each([o](const std::string&) { o->matcher.dropout = o->matcher.dropout_probability > 0; });
  cmd->callback([o, cmd, &exit_code] {
    o->k1_given = cmd->count("--k1") > 0;
    o->k2_given = cmd->count("--k2") > 0;
    o->epochs_given = cmd->count("--epochs") > 0;
    o->lr_given = cmd->count("--lr") > 0;
    o->lr_step_given = cmd->count("--lr-step") > 0;
    o->lr_gamma_given = cmd->count("--lr-gamma") > 0;
    o->width_given = cmd->count("--width") > 0;
    o->blocks_given = cmd->count("--blocks") > 0;
    exit_code = RunTrain(*o);
  });
}

}  // namespace meshae::lab
