// The learned matcher's settings, free of LibTorch so that requests, specs and reports can hold them: the network
// (MatcherConfig), its loss (MatcherLossOptions) and its training (MatcherTrainingOptions), each with its check.
// The network, the loss and the trainer: core/model/matcher_network.h, core/model/matcher_training.h.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "core/nn/matmul_precision.h"

namespace meshae::distributed {
class DataParallelGroup;  // core/distributed/data_parallel.h
}

namespace meshae {

// The network's per-vertex input: the WKS (intrinsic: inputs need no common orientation; the default) or the
// area-normalised xyz (what the authors' code uses; then train with rotation augmentation, since xyz is not
// rotation invariant).
enum class MatcherInput { kWks, kXyz };
const char* MatcherInputName(MatcherInput input);  // "wks", "xyz"

struct MatcherConfig {
  MatcherInput input = MatcherInput::kWks;
  int k = 50;               // eigenfunctions of the functional maps (the paper says 30, its authors' code 50)
  int k_eig = 128;          // eigenpairs DiffusionNet diffuses with
  int wks_energies = 128;   // input channels with the WKS input (xyz: 3)
  int width = 128;          // DiffusionNet C
  int blocks = 4;           // DiffusionNet N
  int features = 128;       // output features (128-256)
  bool dropout = true;      // in training only
  double dropout_probability = 0.5;
  double mu = 100;          // resolvent term of the functional-map solve
  uint64_t seed = 0;
};

// InvalidArgument naming the first field out of range.
absl::Status CheckMatcherConfig(const MatcherConfig& config);

struct MatcherLossOptions {
  // The spatial-spectral coupling term of Cao et al. 2023, weight 0 (off) by default: for each ordered pair (i, j)
  // the soft point map Pi_ji = softmax_rows(<f_j, f_i> / temperature) of the L2-normalised features, restricted
  // to `coupling_vertices` random vertices of each shape (so it costs m^2, not #V_i #V_j), induces the functional
  // map Phi_j^+ Pi_ji Phi_i (Phi_j^+ = Phi_j^T M_j, its sum over the sample scaled by #V_j / m); the term is
  // ||C_ij - that||^2, which ties the learned maps to point maps the features actually define.
  double coupling_weight = 0;
  int coupling_vertices = 1000;
  double coupling_temperature = 0.07;
};
// InvalidArgument naming the field out of range.
absl::Status CheckMatcherLossOptions(const MatcherLossOptions& options);

struct MatcherTrainingOptions {
  // The schedule measured on FAUST_r (docs/results.md, "Stage 1"): 60 epochs of 20 steps, lr 1e-3 halved every 20
  // epochs, reached 1.87 mean geodesic error on the 300 test pairs.
  int epochs = 60;            // 1..kMaxTrainingEpochs
  int shapes_per_step = 4;    // 2..16: a group's pairs, shapes_per_step (shapes_per_step - 1) / 2 of them
  double learning_rate = 1e-3;
  int lr_step_epochs = 20;    // lr x lr_gamma every this many epochs (0: constant)
  double lr_gamma = 0.5;
  double gradient_clip = 1.0;  // the largest global L2 norm of the gradient (0: no clipping)
  MatcherLossOptions loss;
  // xyz input only: each step turns every shape's input by its own random angle about this coordinate axis (0 x,
  // 1 y, 2 z) through the centre; -1 off. The WKS input is intrinsic and ignores it.
  int augment_rotation_axis = -1;
  uint64_t seed = 0;          // groups, dropout, coupling samples and rotation angles
  std::string checkpoint_dir;  // a checkpoint every `checkpoint_every` epochs and at the end (empty: none)
  int checkpoint_every = 1;
  bool resume = false;
  int threads = 0;             // LibTorch intra-op threads (0: leave as configured)
  nn::MatmulPrecision matmul_precision = nn::MatmulPrecision::kFloat32;
  // Shape groups per optimiser step (on each rank when data-parallel), their gradients averaged; 1 by default.
  int groups_per_step = 1;
  // Data-parallel training as the autoencoder's (AutoencoderTrainingOptions::parallel): null trains alone.
  std::shared_ptr<distributed::DataParallelGroup> parallel;
};

// InvalidArgument naming the first option out of range.
absl::Status CheckMatcherTrainingOptions(const MatcherTrainingOptions& options);

}  // namespace meshae
