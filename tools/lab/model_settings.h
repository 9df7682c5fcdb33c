// Settings shared by `meshae-lab train` and `eval`: the progress display of a training run and the precision
// flag. The per-dataset defaults live in core/service/training_request.h, shared with the server.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "core/data/dataset.h"
#include "core/nn/matmul_precision.h"
#include "core/service/model_trainer.h"

namespace meshae::lab {

// "[epoch 3/150] step 240/12000 loss 0.01234 (epoch mean 0.01301) lr 1e-03 ETA 1h02m" on stderr: redrawn in place
// on a terminal, one line per epoch otherwise; basis and example stages as "[stage step/total] item" lines.
ModelTrainingCallback StderrTrainingProgress();

std::string FormatDuration(double seconds);

// --matmul-precision float32|bfloat16 (core/nn/matmul_precision.h) into *precision.
CLI::Option* AddMatmulPrecisionOption(CLI::App* cmd, nn::MatmulPrecision* precision);  // "1h02m", "3m07s", "12.3s"

}  // namespace meshae::lab
