#include "core/model/autoencoder_model.h"

#include <utility>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "core/fmap/spectral_pooling.h"
#include "core/model/autoencoder_model_internal.h"
#include "core/nn/parameter_io.h"

namespace meshae {
namespace {

using Json = nlohmann::json;

nn::MeshAutoencoderOptions NetworkOptions(const AutoencoderConfig& c) {
  nn::MeshAutoencoderOptions o;
  o.latent_features = c.latent_features;
  o.width = c.width;
  o.blocks = c.blocks;
  o.dropout = c.dropout;
  o.dropout_probability = c.dropout_probability;
  o.xyz_in_code = c.xyz_in_code;
  return o;
}

}  // namespace

const char* PoolingKindName(PoolingKind kind) { return kind == PoolingKind::kSpectral ? "spectral" : "global"; }

absl::StatusOr<PoolingKind> ParsePoolingKind(std::string_view name) {
  if (name == "spectral") return PoolingKind::kSpectral;
  if (name == "global") return PoolingKind::kGlobal;
  // A client's string: quote its start only.
  return absl::InvalidArgumentError(absl::StrCat("pooling '", std::string(name.substr(0, 16)), name.size() > 16 ? "...'" : "'",
                                                 ": expected spectral or global"));
}

absl::Status CheckAutoencoderConfig(const AutoencoderConfig& c) {
  if (c.latent_features < 1 || c.latent_features > 65536) {
    return absl::InvalidArgumentError(absl::StrCat("latent_features must be in [1, 65536], got ", c.latent_features));
  }
  if (c.width < 1 || c.width > 4096) return absl::InvalidArgumentError(absl::StrCat("width must be in [1, 4096], got ", c.width));
  if (c.blocks < 1 || c.blocks > 64) return absl::InvalidArgumentError(absl::StrCat("blocks must be in [1, 64], got ", c.blocks));
  if (c.k_eig < 1 || c.k_eig > 4096) return absl::InvalidArgumentError(absl::StrCat("k_eig must be in [1, 4096], got ", c.k_eig));
  if (!(c.dropout_probability >= 0 && c.dropout_probability < 1)) {
    return absl::InvalidArgumentError(absl::StrCat("dropout_probability must be in [0, 1), got ", c.dropout_probability));
  }
  if (c.xyz_in_code && c.latent_features <= 3) {
    return absl::InvalidArgumentError(absl::StrCat("xyz_in_code needs latent_features > 3 (3 of them are the input's "
                                                   "xyz), got ", c.latent_features));
  }
  if (c.xyz_in_code && c.pooling == PoolingKind::kGlobal) {
    // Global pooling is the mass-weighted mean, and of an area-normalised shape's xyz that is its centroid, zero.
    return absl::InvalidArgumentError("xyz_in_code needs spectral pooling: pooled globally, the input's xyz is its "
                                      "centroid, which normalisation makes zero");
  }
  // Each field may be in range and the network still too large to hold (width 4096 x 64 blocks is ~15e9 weights):
  // cap the total, computed as DiffusionNet lays it out (7 C^2 + 4 C per block).
  const double C = c.width, F = c.latent_features;
  const double per_block = 7 * C * C + 4 * C;
  const double learned_features = c.xyz_in_code ? F - 3 : F;
  const double encoder = 4 * C + c.blocks * per_block + (C + 1) * learned_features;
  const double decoder = (F + 3) * C + C + c.blocks * per_block + 3 * C + 3;
  if (encoder + decoder > kMaxAutoencoderParameters) {
    return absl::InvalidArgumentError(absl::StrCat("the network would have ", static_cast<int64_t>(encoder + decoder),
                                                   " parameters; at most ", kMaxAutoencoderParameters,
                                                   " (lower width, blocks or latent_features)"));
  }
  return absl::OkStatus();
}

std::string AutoencoderConfigJson(const AutoencoderConfig& c) {
  return Json{{"pooling", PoolingKindName(c.pooling)}, {"latent_features", c.latent_features}, {"width", c.width},
              {"blocks", c.blocks}, {"dropout", c.dropout},
              {"dropout_probability", c.dropout_probability}, {"xyz_in_code", c.xyz_in_code}, {"k_eig", c.k_eig},
              {"seed", c.seed}}
      .dump();
}

absl::StatusOr<AutoencoderConfig> ParseAutoencoderConfigJson(std::string_view text) {
  const Json j = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) return absl::InvalidArgumentError("autoencoder config is not a JSON object");
  AutoencoderConfig c;
  for (const auto& [key, value] : j.items()) {
    auto int_field = [&](int& out) -> absl::Status {
      if (!value.is_number_integer()) return absl::InvalidArgumentError(absl::StrCat("autoencoder config ", key, " must be an integer"));
      const int64_t v = value.get<int64_t>();
      if (v < -(int64_t{1} << 30) || v > (int64_t{1} << 30)) return absl::InvalidArgumentError(absl::StrCat("autoencoder config ", key, " out of range"));
      out = static_cast<int>(v);
      return absl::OkStatus();
    };
    if (key == "pooling") {
      if (!value.is_string()) return absl::InvalidArgumentError("autoencoder config pooling must be a string");
      MESHAE_ASSIGN_OR_RETURN(c.pooling, ParsePoolingKind(value.get<std::string>()));
    } else if (key == "latent_features") {
      MESHAE_RETURN_IF_ERROR(int_field(c.latent_features));
    } else if (key == "width") {
      MESHAE_RETURN_IF_ERROR(int_field(c.width));
    } else if (key == "blocks") {
      MESHAE_RETURN_IF_ERROR(int_field(c.blocks));
    } else if (key == "k_eig") {
      MESHAE_RETURN_IF_ERROR(int_field(c.k_eig));
    } else if (key == "dropout") {
      if (!value.is_boolean()) return absl::InvalidArgumentError("autoencoder config dropout must be a boolean");
      c.dropout = value.get<bool>();
    } else if (key == "xyz_in_code") {
      // Absent in models written before the option existed: they learned all F features.
      if (!value.is_boolean()) return absl::InvalidArgumentError("autoencoder config xyz_in_code must be a boolean");
      c.xyz_in_code = value.get<bool>();
    } else if (key == "dropout_probability") {
      // Absent in models written before the option existed: they used the default 0.5.
      if (!value.is_number()) return absl::InvalidArgumentError("autoencoder config dropout_probability must be a number");
      c.dropout_probability = value.get<double>();
    } else if (key == "seed") {
      if (!value.is_number_unsigned() && !(value.is_number_integer() && value.get<int64_t>() >= 0)) {
        return absl::InvalidArgumentError("autoencoder config seed must be a non-negative integer");
      }
      c.seed = value.get<uint64_t>();
    } else {
      // Other keys belong to the model's manifest config (k1, k2, maps, training options) and are not ours.
      continue;
    }
  }
  MESHAE_RETURN_IF_ERROR(CheckAutoencoderConfig(c));
  return c;
}

absl::StatusOr<torch::Tensor> AutoencoderModel::Impl::PoolingMatrix(const MeshOperators& shape_ops,
                                                                    const Eigen::MatrixXd& Ytilde_s) const {
  if (config.pooling == PoolingKind::kGlobal) {
    const double total = shape_ops.mass.sum();
    if (!(total > 0) || !std::isfinite(total)) return absl::InvalidArgumentError("shape has no positive mass");
    return nn::ToTensor(Eigen::MatrixXd((shape_ops.mass / total).transpose()));
  }
  MESHAE_ASSIGN_OR_RETURN(const Eigen::MatrixXd pool,
                          SpectralPoolingMatrix(shape_ops.evecs, shape_ops.mass, Ytilde_s, basis->config.k1));
  return nn::ToTensor(pool);
}

AutoencoderModel::AutoencoderModel() : impl_(std::make_unique<Impl>()) {}
AutoencoderModel::~AutoencoderModel() = default;

absl::StatusOr<std::shared_ptr<AutoencoderModel>> AutoencoderModel::Create(std::shared_ptr<const SavedBasis> basis,
                                                                           const AutoencoderConfig& config) {
  if (basis == nullptr) return absl::InvalidArgumentError("no basis");
  MESHAE_RETURN_IF_ERROR(CheckSavedBasis(*basis));
  MESHAE_RETURN_IF_ERROR(CheckAutoencoderConfig(config));
  std::shared_ptr<AutoencoderModel> model(new AutoencoderModel());
  Impl& impl = *model->impl_;
  impl.basis = basis;
  impl.config = config;
  torch::manual_seed(config.seed);
  impl.network = nn::MeshAutoencoder(NetworkOptions(config));
  impl.network->eval();
  const int k1 = basis->config.k1;
  for (const BasisTemplate& t : basis->templates) {
    const std::string where = absl::StrCat("template of category '", t.category, "'");
    nn::TemplateTensors tensors;
    absl::StatusOr<nn::OperatorTensors> ops = nn::ToOperatorTensors(t.operators, config.k_eig);
    if (!ops.ok()) return Annotate(ops.status(), where);
    tensors.ops = *std::move(ops);
    tensors.xyz = nn::ToTensor(Eigen::MatrixXd(t.mesh.V));
    if (config.pooling == PoolingKind::kGlobal) {
      tensors.unpool = torch::ones({t.mesh.V.rows(), 1});
    } else {
      tensors.unpool = nn::ToTensor(Eigen::MatrixXd(t.operators.evecs.leftCols(k1) * t.Ytilde));
    }
    impl.templates.push_back(std::move(tensors));
  }
  return model;
}

const SavedBasis& AutoencoderModel::basis() const { return *impl_->basis; }
int AutoencoderModel::code_rows() const {
  return impl_->config.pooling == PoolingKind::kGlobal ? 1 : impl_->basis->config.k2;
}
int AutoencoderModel::code_cols() const { return impl_->config.latent_features; }
const AutoencoderConfig& AutoencoderModel::config() const { return impl_->config; }
int64_t AutoencoderModel::parameter_count() const { return nn::CountParameters(*impl_->network); }

void AutoencoderModel::SetInferencePrecision(nn::MatmulPrecision precision) {
  impl_->inference_precision = precision;
  if (precision == nn::MatmulPrecision::kBFloat16) {
    for (nn::TemplateTensors& t : impl_->templates) nn::AddBFloat16Copies(t.ops);
  }
}

std::optional<nn::MatmulPrecision> AutoencoderModel::inference_precision() const {
  return impl_->inference_precision;
}

std::string AutoencoderModel::arithmetic() const {
  return std::string(nn::MatmulPrecisionName(impl_->inference_precision.value_or(nn::CurrentMatmulPrecision())));
}

absl::StatusOr<Eigen::MatrixXd> AutoencoderModel::Encode(const MeshOperators& shape_ops,
                                                         const Eigen::MatrixXd& Ytilde_s,
                                                         const VertexMatrix& normalized_xyz) const {
  if (normalized_xyz.rows() != shape_ops.num_vertices()) {
    return absl::InvalidArgumentError(absl::StrCat("shape has ", normalized_xyz.rows(), " vertices but its operators ",
                                                   shape_ops.num_vertices()));
  }
  if (!normalized_xyz.allFinite()) return absl::InvalidArgumentError("shape has non-finite coordinates");
  if (impl_->config.pooling == PoolingKind::kSpectral && Ytilde_s.cols() != code_rows()) {
    return absl::InvalidArgumentError(absl::StrCat("shape basis has ", Ytilde_s.cols(), " columns, the model's k2 is ",
                                                   code_rows()));
  }
  Eigen::MatrixXd out;
  std::optional<nn::ScopedMatmulPrecision> precision;  // before the conversion: it makes the bfloat16 copies
  if (impl_->inference_precision) precision.emplace(*impl_->inference_precision);
  try {
    MESHAE_ASSIGN_OR_RETURN(const nn::OperatorTensors ops, nn::ToOperatorTensors(shape_ops, impl_->config.k_eig));
    MESHAE_ASSIGN_OR_RETURN(const torch::Tensor pool, impl_->PoolingMatrix(shape_ops, Ytilde_s));
    torch::NoGradGuard no_grad;
    out = nn::ToEigen(impl_->network->Encode(nn::ToTensor(Eigen::MatrixXd(normalized_xyz)), ops, pool));
  } catch (const c10::Error& e) {
    // Never let LibTorch take the serving process down: the inputs were checked, so this is our bug or a resource
    // limit; report it on this request.
    return absl::InternalError(absl::StrCat("encoder: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("encoder: ", e.what()));
  }
  if (!out.allFinite()) return absl::InternalError("the encoder produced non-finite values");
  return out;
}

absl::StatusOr<VertexMatrix> AutoencoderModel::Decode(int template_index, const Eigen::MatrixXd& z) const {
  if (template_index < 0 || template_index >= static_cast<int>(impl_->templates.size())) {
    return absl::OutOfRangeError(
        absl::StrCat("template index ", template_index, " outside [0, ", impl_->templates.size(), ")"));
  }
  if (z.rows() != code_rows() || z.cols() != code_cols()) {
    return absl::InvalidArgumentError(absl::StrCat("latent code is ", z.rows(), " by ", z.cols(), ", the model's is ",
                                                   code_rows(), " by ", code_cols()));
  }
  if (!z.allFinite()) return absl::InvalidArgumentError("latent code has non-finite entries");
  VertexMatrix out;
  std::optional<nn::ScopedMatmulPrecision> precision;
  if (impl_->inference_precision) precision.emplace(*impl_->inference_precision);
  try {
    torch::NoGradGuard no_grad;
    out = nn::ToEigen(impl_->network->Decode(nn::ToTensor(z), impl_->templates[template_index]));
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("decoder: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("decoder: ", e.what()));
  }
  if (!out.allFinite()) return absl::InternalError("the decoder produced non-finite values");
  return out;
}

std::string AutoencoderModel::SerializeWeights() const { return nn::SerializeParameters(*impl_->network); }

absl::Status AutoencoderModel::LoadWeights(std::string_view bytes) {
  return nn::LoadParameters(*impl_->network, bytes);
}

}  // namespace meshae
