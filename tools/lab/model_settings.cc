#include "tools/lab/model_settings.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <string>

#include "absl/strings/str_format.h"

namespace meshae::lab {

CLI::Option* AddMatmulPrecisionOption(CLI::App* cmd, nn::MatmulPrecision* precision) {
  const std::map<std::string, nn::MatmulPrecision> names = {{"float32", nn::MatmulPrecision::kFloat32},
                                                            {"bfloat16", nn::MatmulPrecision::kBFloat16}};
  return cmd
      ->add_option("--matmul-precision", *precision,
                   "precision of the DiffusionNet blocks' products: float32 (default) or bfloat16 (mixed precision; "
                   "~2x faster on CPUs with AMX / AVX-512 BF16, see docs/benchmarks.md)")
      ->transform(CLI::CheckedTransformer(names));
}

std::string FormatDuration(double seconds) {
  if (seconds < 0) return "?";
  if (seconds < 60) return absl::StrFormat("%.1fs", seconds);
  const int64_t s = static_cast<int64_t>(seconds + 0.5);
  if (s < 3600) return absl::StrFormat("%dm%02ds", s / 60, s % 60);
  return absl::StrFormat("%dh%02dm", s / 3600, (s % 3600) / 60);
}

ModelTrainingCallback StderrTrainingProgress() {
  const bool terminal = isatty(STDERR_FILENO) != 0;
  return [terminal, last_epoch = 0, last_stage = std::string()](const ModelTrainingProgress& p) mutable {
    if (p.epochs <= 0) {  // the stages before a training: one line every 5 %
      const int64_t every = std::max<int64_t>(1, p.total / 20);
      if (p.step == 1 || p.step == p.total || p.step % every == 0) {
        std::fprintf(stderr, "[%s %lld/%lld] %s\n", p.stage.c_str(), static_cast<long long>(p.step),
                     static_cast<long long>(p.total), p.item.c_str());
      }
      return absl::OkStatus();
    }
    const int64_t per_epoch = p.epochs > 0 ? std::max<int64_t>(1, p.total / std::max(1, p.epochs)) : 1;
    const bool epoch_end = p.step % per_epoch == 0 || p.step == p.total;
    const int width = 24;
    const int filled = p.total > 0 ? static_cast<int>(width * p.step / p.total) : 0;
    const std::string bar = std::string(filled, '#') + std::string(width - filled, ' ');
    // "training", or "matcher-training" (the matcher a --maps learned run trains first), named as such.
    const std::string who = p.stage == "training" ? "" : p.stage + " ";
    const std::string line = absl::StrFormat("[%sepoch %d/%d] [%s] step %d/%d loss %.5g (epoch mean %.5g) ETA %s",
                                             who, p.epoch, p.epochs, bar, p.step, p.total, p.loss, p.epoch_loss,
                                             FormatDuration(p.eta_seconds));
    if (terminal) {
      std::fprintf(stderr, "\r%s\033[K%s", line.c_str(), p.step == p.total ? "\n" : "");
    } else if (epoch_end && (p.epoch != last_epoch || p.stage != last_stage)) {
      std::fprintf(stderr, "%s\n", line.c_str());
      last_epoch = p.epoch;
      last_stage = p.stage;
    }
    return absl::OkStatus();
  };
}

}  // namespace meshae::lab
