#include "core/nn/diffusion_net.h"

#include <string>

#include <ATen/Parallel.h>

#include "core/nn/fast_dropout.h"
#include "core/nn/matmul_precision.h"

namespace meshae::nn {
namespace {

// pre[i] = gx[i] * bre[i] + gy[i] * bim[i] from gxy = [gx | gy] and b = [bre | bim] (#V by 2C each): one pass, and
// a backward that writes both input gradients in one pass (instead of a full-size product, a strided sum and their
// expanded backward).
__attribute__((target_clones("avx512f", "avx2", "default")))
void PairedDotRows(int64_t begin, int64_t end, int64_t c, const float* gxy, const float* b, float* out) {
  for (int64_t i = begin; i < end; ++i) {
    const float* g = gxy + i * 2 * c;
    const float* w = b + i * 2 * c;
    float* o = out + i * c;
    for (int64_t k = 0; k < c; ++k) o[k] = g[k] * w[k] + g[c + k] * w[c + k];
  }
}

__attribute__((target_clones("avx512f", "avx2", "default")))
void PairedDotBackwardRows(int64_t begin, int64_t end, int64_t c, const float* gxy, const float* b, const float* d,
                           float* dgxy, float* db) {
  for (int64_t i = begin; i < end; ++i) {
    const float* g = gxy + i * 2 * c;
    const float* w = b + i * 2 * c;
    const float* di = d + i * c;
    float* dg = dgxy + i * 2 * c;
    float* dw = db + i * 2 * c;
    for (int64_t k = 0; k < c; ++k) {
      dg[k] = di[k] * w[k];
      dg[c + k] = di[k] * w[c + k];
      dw[k] = di[k] * g[k];
      dw[c + k] = di[k] * g[c + k];
    }
  }
}

class PairedDotFunction : public torch::autograd::Function<PairedDotFunction> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& gxy_in,
                               const torch::Tensor& b_in) {
    const torch::Tensor gxy = gxy_in.contiguous(), b = b_in.contiguous();
    ctx->save_for_backward({gxy, b});
    const int64_t n = gxy.size(0), c = gxy.size(1) / 2;
    torch::Tensor out = torch::empty({n, c}, gxy.options());
    const float* g = gxy.data_ptr<float>();
    const float* w = b.data_ptr<float>();
    float* o = out.data_ptr<float>();
    at::parallel_for(0, n, 512, [&](int64_t lo, int64_t hi) { PairedDotRows(lo, hi, c, g, w, o); });
    return out;
  }
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad_outputs) {
    const auto saved = ctx->get_saved_variables();
    const torch::Tensor& gxy = saved[0];
    const torch::Tensor& b = saved[1];
    const torch::Tensor d = grad_outputs[0].contiguous();
    const int64_t n = gxy.size(0), c = gxy.size(1) / 2;
    torch::Tensor dgxy = torch::empty_like(gxy), db = torch::empty_like(b);
    const float* g = gxy.data_ptr<float>();
    const float* w = b.data_ptr<float>();
    const float* dp = d.data_ptr<float>();
    float* dg = dgxy.data_ptr<float>();
    float* dw = db.data_ptr<float>();
    at::parallel_for(0, n, 512, [&](int64_t lo, int64_t hi) { PairedDotBackwardRows(lo, hi, c, g, w, dp, dg, dw); });
    return {dgxy, db};
  }
};

constexpr auto kBF16 = torch::kBFloat16;

// A bfloat16 copy of an operator: the one OperatorTensors holds when it was converted under bfloat16, else a cast.
torch::Tensor InBFloat16(const torch::Tensor& low_precision_copy, const torch::Tensor& full) {
  return low_precision_copy.defined() ? low_precision_copy : full.to(kBF16);
}

torch::Tensor PairedDot(const torch::Tensor& gxy, const torch::Tensor& b) {
  if (gxy.is_cpu() && gxy.scalar_type() == torch::kFloat32 && b.scalar_type() == torch::kFloat32) {
    return PairedDotFunction::apply(gxy, b);
  }
  const int64_t n = gxy.size(0), c = gxy.size(1) / 2;
  return (gxy * b).view({n, 2, c}).sum(1);
}

}  // namespace

LearnedTimeDiffusionImpl::LearnedTimeDiffusionImpl(int channels) {
  time = register_parameter("time", torch::zeros({channels}));
}

torch::Tensor LearnedTimeDiffusionImpl::Decay(const OperatorTensors& ops) {
  // Training clamps the parameter itself (as the reference does): a functional clamp would give t = 0 (its
  // initial value) a zero gradient forever. Inference must not write to shared parameters (several threads may
  // run the same model), so it clamps a copy.
  torch::Tensor t = time;
  if (is_training()) {
    torch::NoGradGuard no_grad;
    time.clamp_(kMinDiffusionTime);
  } else {
    t = time.clamp_min(kMinDiffusionTime);
  }
  return torch::exp(-ops.evals.unsqueeze(1) * t.unsqueeze(0));  // k by C
}

void ClampDiffusionTimes(torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  for (const std::shared_ptr<torch::nn::Module>& m : module.modules(/*include_self=*/true)) {
    if (auto* diffusion = dynamic_cast<LearnedTimeDiffusionImpl*>(m.get())) diffusion->time.clamp_(kMinDiffusionTime);
  }
}

torch::Tensor LearnedTimeDiffusionImpl::forward(const torch::Tensor& x, const OperatorTensors& ops) {
  const torch::Tensor spectral = torch::mm(ops.evecs_t_mass, x);  // k by C
  return torch::mm(ops.evecs, spectral * Decay(ops));             // #V by C
}

torch::Tensor LearnedTimeDiffusionImpl::ForwardBFloat16(const torch::Tensor& x_bf16, const OperatorTensors& ops) {
  const torch::Tensor spectral =
      torch::mm(InBFloat16(ops.evecs_t_mass_bf16, ops.evecs_t_mass), x_bf16).to(torch::kFloat32);  // k by C
  return torch::mm(InBFloat16(ops.evecs_bf16, ops.evecs), (spectral * Decay(ops)).to(kBF16));    // #V by C
}

SpatialGradientFeaturesImpl::SpatialGradientFeaturesImpl(int channels) {
  a_real = register_module("a_real", torch::nn::Linear(torch::nn::LinearOptions(channels, channels).bias(false)));
  a_imag = register_module("a_imag", torch::nn::Linear(torch::nn::LinearOptions(channels, channels).bias(false)));
}

torch::Tensor SpatialGradientFeaturesImpl::ComplexLinearWeight() const {
  const torch::Tensor are_t = a_real->weight.t(), aim_t = a_imag->weight.t();
  return torch::cat({torch::cat({are_t, aim_t}, 1), torch::cat({-aim_t, are_t}, 1)}, 0);
}

torch::Tensor SpatialGradientFeaturesImpl::forward(const torch::Tensor& x_diffused, const OperatorTensors& ops) {
  // [gx | gy] (#V by 2C) from one pass over the neighbours, then Are and Aim as one 2C x 2C product:
  //   [gx | gy] [[Are^T, Aim^T], [-Aim^T, Are^T]] = [Are gx - Aim gy | Aim gx + Are gy] = [bre | bim]
  // (measured: narrowing a stacked 2#V by C product into gx, gy and re, im cost a zero-filled full-size tensor per
  // slice in the backward; this layout has no slices and one larger GEMM instead of two).
  const torch::Tensor gxy = GradientProduct(ops, x_diffused);
  const torch::Tensor b = CurrentMatmulPrecision() == MatmulPrecision::kBFloat16
                              ? torch::mm(gxy.to(kBF16), ComplexLinearWeight().to(kBF16)).to(torch::kFloat32)
                              : torch::mm(gxy, ComplexLinearWeight());  // [bre | bim]
  return torch::tanh(PairedDot(gxy, b));                                 // tanh(gx * bre + gy * bim)
}

DiffusionNetBlockImpl::DiffusionNetBlockImpl(int width, bool dropout, double dropout_probability) {
  diffusion = register_module("diffusion", LearnedTimeDiffusion(width));
  gradient_features = register_module("gradient_features", SpatialGradientFeatures(width));
  mlp = torch::nn::Sequential();
  mlp->push_back(torch::nn::Linear(3 * width, width));
  mlp->push_back(torch::nn::ReLU());
  if (dropout) mlp->push_back(FastDropout(dropout_probability));
  mlp->push_back(torch::nn::Linear(width, width));
  mlp->push_back(torch::nn::ReLU());
  if (dropout) mlp->push_back(FastDropout(dropout_probability));
  mlp->push_back(torch::nn::Linear(width, width));
  mlp = register_module("mlp", mlp);
}

torch::Tensor DiffusionNetBlockImpl::forward(const torch::Tensor& x, const OperatorTensors& ops) {
  if (CurrentMatmulPrecision() == MatmulPrecision::kBFloat16 && x.scalar_type() == torch::kFloat32) {
    return ForwardBFloat16(x, ops);
  }
  const torch::Tensor x_diffused = diffusion(x, ops);
  const torch::Tensor g = gradient_features(x_diffused, ops);
  return x + mlp->forward(torch::cat({x, x_diffused, g}, 1));
}

// The same block with bfloat16 products (core/nn/matmul_precision.h). Casting a #V by C tensor costs about as much
// as a bfloat16 product with it (measured for 5000 x 384 on one core: docs/benchmarks.md, "DiffusionNet
// (LibTorch)"), so each activation is cast once and kept in the precision its consumers want: x and x_d in
// bfloat16 for the products and the MLP's input, x_d also in float32 for the gradient kernel; the MLP's hidden
// layers stay bfloat16 (bias added there, as autocast does) and only its output returns to float32 for the
// residual sum.
torch::Tensor DiffusionNetBlockImpl::ForwardBFloat16(const torch::Tensor& x, const OperatorTensors& ops) {
  const torch::Tensor x_bf16 = x.to(kBF16);
  const torch::Tensor x_diffused_bf16 = diffusion->ForwardBFloat16(x_bf16, ops);
  const torch::Tensor g = gradient_features(x_diffused_bf16.to(torch::kFloat32), ops);
  torch::Tensor h = torch::cat({x_bf16, x_diffused_bf16, g.to(kBF16)}, 1);
  for (torch::nn::AnyModule& layer : *mlp) {
    if (const auto* linear = layer.ptr()->as<torch::nn::LinearImpl>()) {
      h = torch::addmm(linear->bias.to(kBF16), h, linear->weight.to(kBF16).t());
    } else if (layer.ptr()->as<FastDropoutImpl>() != nullptr) {
      h = layer.forward(h.to(torch::kFloat32)).to(kBF16);  // FastDropout's hashed masks are float32-only
    } else {
      h = layer.forward(h);
    }
  }
  // (Measured: computing the last linear layer in float32 instead, so that the block's update is not rounded to
  // 8 bits, left the FAUST_r model's bfloat16 score all but unchanged: the rounding inside dominates; docs/results.md,
  // "Figures recorded from earlier measurements".)
  return x + h.to(torch::kFloat32);
}

DiffusionNetImpl::DiffusionNetImpl(const DiffusionNetOptions& options) : options_(options) {
  first = register_module("first", torch::nn::Linear(options.in_channels, options.width));
  for (int b = 0; b < options.blocks; ++b) {
    blocks.push_back(register_module("block" + std::to_string(b),
                                     DiffusionNetBlock(options.width, options.dropout, options.dropout_probability)));
  }
  last = register_module("last", torch::nn::Linear(options.width, options.out_channels));
}

torch::Tensor DiffusionNetImpl::forward(const torch::Tensor& x, const OperatorTensors& ops) {
  torch::Tensor h = first(x);
  for (DiffusionNetBlock& block : blocks) h = block(h, ops);
  return last(h);
}

int64_t CountParameters(const torch::nn::Module& module) {
  int64_t count = 0;
  for (const torch::Tensor& p : module.parameters()) count += p.numel();
  return count;
}

}  // namespace meshae::nn
