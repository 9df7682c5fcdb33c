// Unsupervised training of the learned matcher (docs/design.md section 8, the paper's stage 1): no correspondence
// is read. Every step takes a group of shapes of one category, runs the network once per shape and puts every
// pair of the group into the loss (MatcherLoss), so one forward pass serves several pairs. Each epoch partitions
// every category's shapes into such groups after a seeded shuffle (each shape is in one group per epoch); Adam with
// step learning-rate decay and gradient-norm clipping; a checkpoint every epoch and resumption from it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/model/matcher_config.h"
#include "core/model/matcher_network.h"
#include "core/model/training_progress.h"
#include "core/nn/matmul_precision.h"

namespace meshae {

struct MatcherTrainingShape {
  std::string name;
  std::string category;  // groups never mix categories (the paper trains per category)
  MatcherShape shape;
};

// The groups of one epoch: every category's shapes (indices into `categories`) shuffled by `generator` and cut
// into groups of `shapes_per_step`; a last group of one gets a second shape of its category drawn at random, and a
// category of one shape forms no group. Exposed for its test.
std::vector<std::vector<int>> MatcherEpochGroups(const std::vector<std::string>& categories, int shapes_per_step,
                                                 std::mt19937_64& generator);

// InvalidArgument for bad options, shapes that do not fit the network, or no category with two shapes; errors of
// checkpoint I/O naming the file; Internal for a diverged loss; the callback's status when it stops training.
// Leaves the network in inference mode.
absl::StatusOr<TrainingReport> TrainMatcher(MatcherNetwork& network, const std::vector<MatcherTrainingShape>& shapes,
                                            const MatcherTrainingOptions& options,
                                            const TrainingProgressCallback& progress = nullptr);

}  // namespace meshae
