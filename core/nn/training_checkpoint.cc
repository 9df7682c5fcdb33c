#include "core/nn/training_checkpoint.h"

#include <filesystem>

#include <spdlog/spdlog.h>

#include "absl/strings/str_cat.h"

namespace meshae::nn {

absl::Status SaveTrainingCheckpoint(const std::string& dir, torch::nn::Module& network, torch::optim::Optimizer& optimizer,
                                    const WeightAverage* average, int epoch) {
  const std::string path = absl::StrCat(dir, "/", kCheckpointFileName), temp = path + ".tmp";
  try {
    torch::serialize::OutputArchive archive, net_archive, opt_archive;
    network.save(net_archive);
    optimizer.save(opt_archive);
    archive.write("network", net_archive);
    archive.write("optimizer", opt_archive);
    if (average != nullptr) {
      torch::serialize::OutputArchive average_archive;
      average->Save(average_archive);
      archive.write("weight_average", average_archive);
    }
    archive.write("epoch", torch::tensor(static_cast<int64_t>(epoch)));
    archive.save_to(temp);
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("writing checkpoint ", temp, ": ", e.what_without_backtrace()));
  }
  std::error_code ec;
  std::filesystem::rename(temp, path, ec);
  if (ec) return absl::InternalError(absl::StrCat("renaming checkpoint onto ", path, ": ", ec.message()));
  return absl::OkStatus();
}

absl::StatusOr<int> LoadTrainingCheckpoint(const std::string& dir, torch::nn::Module& network,
                                           torch::optim::Optimizer& optimizer, WeightAverage* average) {
  const std::string path = absl::StrCat(dir, "/", kCheckpointFileName);
  if (!std::filesystem::exists(path)) return 0;
  try {
    torch::serialize::InputArchive archive, net_archive, opt_archive;
    archive.load_from(path);
    archive.read("network", net_archive);
    archive.read("optimizer", opt_archive);
    network.load(net_archive);
    optimizer.load(opt_archive);
    if (average != nullptr) {
      torch::serialize::InputArchive average_archive;
      if (!archive.try_read("weight_average", average_archive) || !average->Load(average_archive)) {
        spdlog::warn("checkpoint {} has no weight average: averaging restarts from its weights", path);
        average->Reset();
      }
    }
    torch::Tensor epoch;
    archive.read("epoch", epoch);
    return static_cast<int>(epoch.item<int64_t>());
  } catch (const c10::Error& e) {
    return absl::FailedPreconditionError(
        absl::StrCat("checkpoint ", path, " does not fit this model (", e.what_without_backtrace(), ")"));
  }
}

}  // namespace meshae::nn
