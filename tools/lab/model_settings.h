// Settings shared by `meshae-lab train` and `eval`: the model kinds the lab trains, the per-dataset defaults of
// DESIGN.md section 7, and the progress display of a training run.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "core/data/dataset.h"
#include "core/nn/matmul_precision.h"
#include "core/service/model_trainer.h"

namespace meshae::lab {

// The paper's configurations: FAUST k1 48, k2 45, F 22; GALLOP k1 33, k2 26, F 40. Other layouts: FAUST's.
struct DatasetDefaults {
  int k1 = 48, k2 = 45, latent_features = 22;
};
DatasetDefaults DefaultsFor(const Dataset& dataset);

// "[epoch 3/150] step 240/12000 loss 0.01234 (epoch mean 0.01301) lr 1e-03 ETA 1h02m" on stderr: redrawn in place
// on a terminal, one line per epoch otherwise; basis and example stages as "[stage step/total] item" lines.
ModelTrainingCallback StderrTrainingProgress();

std::string FormatDuration(double seconds);

// --matmul-precision float32|bfloat16 (core/nn/matmul_precision.h) into *precision.
CLI::Option* AddMatmulPrecisionOption(CLI::App* cmd, nn::MatmulPrecision* precision);  // "1h02m", "3m07s", "12.3s"

}  // namespace meshae::lab
