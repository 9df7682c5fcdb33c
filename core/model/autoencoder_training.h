// Supervised training of an AutoencoderModel (docs/design.md section 7): Adam (lr 1e-3, betas 0.9 / 0.99), batch 1
// (or more, averaged), lr x 0.7 every 50 epochs, seeded shuffles, checkpoints every N epochs and resumption from the
// last one, in one process or data-parallel over several (docs/design.md section 14).
//
// Loss per example: L1 = (1/#V_t) sum_v ||Xhat_v - X_s[T_ts[v]]||^2, plus lambda L2 with
// L2 = mean over pairs (a, b) of a vertex subset S of (D(X_a, X_b) - D(Xhat_a, Xhat_b))^2, D the squared distance
// (the paper's) or the distance, the SAME index set S for both distance matrices (all template vertices, or a
// random `distance_loss_max_vertices` of them, drawn afresh every step); sums instead of means as an option.
// lambda 0 (the default with ground-truth maps) skips L2. The loss itself: core/nn/reconstruction_loss.h.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/mesh/tri_mesh.h"
#include "core/model/autoencoder_model.h"
#include "core/model/training_progress.h"
#include "core/nn/matmul_precision.h"
#include "core/nn/reconstruction_loss_options.h"
#include "core/spectral/mesh_operators.h"

namespace meshae::distributed {
class DataParallelGroup;  // core/distributed/data_parallel.h
}

namespace meshae {

// One training (or evaluation) shape, everything precomputed.
struct AutoencoderExample {
  std::string name;
  std::string category;
  int template_index = 0;
  std::shared_ptr<const MeshOperators> ops;  // of the area-normalised shape, k_eig eigenpairs + gradients
  VertexMatrix xyz;                          // area-normalised shape (the encoder's input)
  Eigen::MatrixXd Ytilde;                    // k1 by k2: the shape's latent basis C_ts Ytilde_t
  VertexMatrix target;                       // #V_t by 3: the shape on the template's vertices, X_s[T_ts]
};

// Epochs a training may ask for (a request's cap: 100000 epochs of one shape is already days).
inline constexpr int kMaxTrainingEpochs = 100000;

struct AutoencoderTrainingOptions {
  int epochs = 150;  // 1..kMaxTrainingEpochs
  double learning_rate = 1e-3;
  double beta1 = 0.9, beta2 = 0.99;
  int lr_step_epochs = 50;  // lr x lr_gamma every this many epochs (0: constant)
  double lr_gamma = 0.7;
  double distance_loss_weight = 0;  // lambda
  int distance_loss_max_vertices = 20000;
  // How L2 measures distances and how both terms are reduced (core/nn/reconstruction_loss_options.h).
  nn::DistanceLossForm distance_loss_form = nn::DistanceLossForm::kSquared;
  nn::LossReduction loss_reduction = nn::LossReduction::kMean;
  uint64_t seed = 0;                // shuffles, dropout, distance-loss subsets and augmentation angles
  // Augmentation: each step turns the input and its target by one random angle about this coordinate axis
  // (0 x, 1 y, 2 z) through the shape's centre; -1: off (the paper's setting). The encoder reads xyz, which is not
  // rotation invariant, so a test shape turned away from every training pose is out of distribution without it.
  int augment_rotation_axis = -1;  // ParseRotationAxis turns "x" / "y" / "z" / "" into this
  // Augmentation: each step stretches the input and its target along x, y and z by three independent factors
  // drawn log-uniformly from [1 / (1 + s), 1 + s]; 0: off (the paper's setting). Bodies of new individuals differ
  // from the training ones mostly in their proportions, which a stretch imitates; the operators stay those of the
  // unstretched shape, so the network also sees slightly inconsistent geometry (more augmentation, not less).
  double augment_scale = 0;
  // Weight averaging: keep an exponential moving average of the weights, avg = d avg + (1 - d) w after every
  // step, and leave the model with the average at the end; 0: off (the paper's setting). Batch-1 Adam wanders
  // around a minimum by a step size's worth; the average sits nearer its centre. With d = 0.999 the average spans
  // the last ~1000 steps. Checkpoints carry the average, so --resume continues it.
  double weight_average_decay = 0;
  // Checkpoints: every `checkpoint_every` epochs (and at the end) into `checkpoint_dir` (empty: none).
  std::string checkpoint_dir;
  int checkpoint_every = 10;
  bool resume = false;  // continue from the checkpoint in checkpoint_dir when there is one
  int threads = 0;      // LibTorch intra-op threads (0: leave as configured)
  // Precision of the networks' block products for this run (core/nn/matmul_precision.h); the weights, optimiser
  // and checkpoints stay float32 either way, so a run may resume in the other precision.
  nn::MatmulPrecision matmul_precision = nn::MatmulPrecision::kFloat32;
  // Examples per optimiser step (on each rank when data-parallel): their gradients are averaged. 1 is the paper's.
  int batch_size = 1;
  // Data-parallel training (docs/design.md section 14): null trains in this process alone. With a group, every
  // rank gets the same examples and options, trains its share of every step (core/distributed/step_shard.h) and
  // averages gradients with the others; only rank 0 writes checkpoints (and sends them to the others on resume).
  // A run of W ranks with batch b follows the same trajectory as one process with batch W x b.
  std::shared_ptr<distributed::DataParallelGroup> parallel;
};

inline constexpr int kMaxBatchSize = 4096;

// InvalidArgument naming the first option out of range: the one check of these options, which ResolveTraining
// (core/service/training_request.h) runs on every request and TrainAutoencoder on its arguments.
absl::Status CheckAutoencoderTrainingOptions(const AutoencoderTrainingOptions& options);

// The loss settings of `options` (weight, form, reduction, subset size).
nn::ReconstructionLossOptions LossOptionsOf(const AutoencoderTrainingOptions& options);

// "x", "y", "z" -> 0, 1, 2 and "" -> -1 (off), for AutoencoderTrainingOptions::augment_rotation_axis;
// InvalidArgument for anything else (quoting at most its first 16 characters).
absl::StatusOr<int> ParseRotationAxis(std::string_view name);

// The stretch of one augmented step (AutoencoderTrainingOptions::augment_scale = s): three independent factors,
// log-uniform in [1 / (1 + s), 1 + s] (so a stretch and its inverse are equally likely); s = 0 gives ones.
std::array<double, 3> RandomStretch(double s, std::mt19937_64& generator);

// InvalidArgument for no examples, examples that do not fit the model (template index, Ytilde or target shape),
// or bad options; errors of checkpoint I/O (naming the file); the callback's status when it stops training.
// Leaves the model in inference mode with the trained weights (their average with weight_average_decay > 0).
absl::StatusOr<TrainingReport> TrainAutoencoder(AutoencoderModel& model,
                                                const std::vector<AutoencoderExample>& examples,
                                                const AutoencoderTrainingOptions& options,
                                                const TrainingProgressCallback& progress = nullptr);

// The training loss (L1 + lambda L2 over all template vertices) of `model` on one example, without training.
absl::StatusOr<double> AutoencoderLoss(const AutoencoderModel& model, const AutoencoderExample& example,
                                       const nn::ReconstructionLossOptions& loss = {});

}  // namespace meshae
