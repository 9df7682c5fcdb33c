#include "core/nn/parameter_io.h"

#include <map>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/common/binary_io.h"
#include "core/common/status_macros.h"

namespace meshae::nn {
namespace {

constexpr std::string_view kMagic = "MESHAEW1";
constexpr uint64_t kMaxTensors = 100000;
constexpr uint64_t kMaxDims = 8;

std::map<std::string, torch::Tensor> NamedTensors(const torch::nn::Module& module) {
  std::map<std::string, torch::Tensor> named;
  for (const auto& item : module.named_parameters(/*recurse=*/true)) named[item.key()] = item.value();
  for (const auto& item : module.named_buffers(/*recurse=*/true)) named[item.key()] = item.value();
  return named;
}

std::string ShapeText(const std::vector<int64_t>& dims) { return absl::StrCat("[", absl::StrJoin(dims, ", "), "]"); }

}  // namespace

std::string SerializeParameters(const torch::nn::Module& module) {
  ByteWriter out;
  out.PutBytes(kMagic.data(), kMagic.size());
  const auto named = NamedTensors(module);
  out.Put<uint64_t>(named.size());
  for (const auto& [name, tensor] : named) {
    const torch::Tensor t = tensor.detach().to(torch::kCPU, torch::kFloat32).contiguous();
    out.PutString(name);
    out.Put<uint64_t>(t.dim());
    for (int64_t d = 0; d < t.dim(); ++d) out.Put<int64_t>(t.size(d));
    out.PutArray(t.data_ptr<float>(), t.numel());
  }
  return out.Release();
}

absl::Status LoadParameters(torch::nn::Module& module, std::string_view bytes) {
  if (bytes.size() < kMagic.size() || bytes.substr(0, kMagic.size()) != kMagic) {
    return absl::DataLossError("weights: not a meshae weights file (bad magic)");
  }
  ByteReader in(bytes.substr(kMagic.size()));
  auto named = NamedTensors(module);
  uint64_t count = 0;
  MESHAE_RETURN_IF_ERROR(in.Get(count));
  if (count > kMaxTensors) return absl::DataLossError(absl::StrCat("weights: implausible tensor count ", count));
  std::map<std::string, torch::Tensor> loaded;
  for (uint64_t i = 0; i < count; ++i) {
    std::string name;
    MESHAE_RETURN_IF_ERROR(in.GetString(name, 4096));
    uint64_t ndim = 0;
    MESHAE_RETURN_IF_ERROR(in.Get(ndim));
    if (ndim > kMaxDims) return absl::DataLossError(absl::StrCat("weights: tensor '", name, "' has ", ndim, " dims"));
    std::vector<int64_t> dims(ndim);
    for (auto& d : dims) MESHAE_RETURN_IF_ERROR(in.Get(d));
    auto it = named.find(name);
    if (it == named.end()) {
      return absl::InvalidArgumentError(absl::StrCat("weights: tensor '", name, "' is not part of this model"));
    }
    if (loaded.count(name)) return absl::InvalidArgumentError(absl::StrCat("weights: tensor '", name, "' twice"));
    const std::vector<int64_t> expected = it->second.sizes().vec();
    if (dims != expected) {
      return absl::InvalidArgumentError(absl::StrCat("weights: tensor '", name, "' has shape ", ShapeText(dims),
                                                     ", the model expects ", ShapeText(expected)));
    }
    torch::Tensor t = torch::empty(dims, torch::kFloat32);
    MESHAE_RETURN_IF_ERROR(in.GetArray(t.data_ptr<float>(), static_cast<uint64_t>(t.numel())));
    if (!torch::isfinite(t).all().item<bool>()) {
      return absl::InvalidArgumentError(absl::StrCat("weights: tensor '", name, "' has non-finite values"));
    }
    loaded[name] = t;
  }
  if (in.remaining() != 0) return absl::DataLossError(absl::StrCat("weights: ", in.remaining(), " trailing bytes"));
  for (const auto& [name, tensor] : named) {
    if (!loaded.count(name)) return absl::InvalidArgumentError(absl::StrCat("weights: tensor '", name, "' missing"));
  }
  torch::NoGradGuard no_grad;
  for (auto& [name, tensor] : named) tensor.copy_(loaded[name].to(tensor.device(), tensor.scalar_type()));
  return absl::OkStatus();
}

}  // namespace meshae::nn
