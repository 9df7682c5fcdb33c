#include "core/nn/diffusion_net.h"

#include <string>

namespace meshae::nn {

LearnedTimeDiffusionImpl::LearnedTimeDiffusionImpl(int channels) {
  time = register_parameter("time", torch::zeros({channels}));
}

torch::Tensor LearnedTimeDiffusionImpl::forward(const torch::Tensor& x, const OperatorTensors& ops) {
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
  const torch::Tensor spectral = torch::mm(ops.evecs_t_mass, x);                        // k by C
  const torch::Tensor decay = torch::exp(-ops.evals.unsqueeze(1) * t.unsqueeze(0));  // k by C
  return torch::mm(ops.evecs, spectral * decay);                                      // #V by C
}

SpatialGradientFeaturesImpl::SpatialGradientFeaturesImpl(int channels) {
  a_real = register_module("a_real", torch::nn::Linear(torch::nn::LinearOptions(channels, channels).bias(false)));
  a_imag = register_module("a_imag", torch::nn::Linear(torch::nn::LinearOptions(channels, channels).bias(false)));
}

torch::Tensor SpatialGradientFeaturesImpl::forward(const torch::Tensor& x_diffused, const OperatorTensors& ops) {
  const int64_t n = x_diffused.size(0);
  // [gx; gy] from one sparse product, then each of Are, Aim applied once to both halves.
  const torch::Tensor g = torch::mm(ops.gradients, x_diffused);  // 2#V by C
  const torch::Tensor re = a_real(g), im = a_imag(g);
  const torch::Tensor gx = g.narrow(0, 0, n), gy = g.narrow(0, n, n);
  const torch::Tensor bre = re.narrow(0, 0, n) - im.narrow(0, n, n);  // Are gx - Aim gy
  const torch::Tensor bim = re.narrow(0, n, n) + im.narrow(0, 0, n);  // Are gy + Aim gx
  return torch::tanh(gx * bre + gy * bim);
}

DiffusionNetBlockImpl::DiffusionNetBlockImpl(int width, bool dropout, double dropout_probability) {
  diffusion = register_module("diffusion", LearnedTimeDiffusion(width));
  gradient_features = register_module("gradient_features", SpatialGradientFeatures(width));
  mlp = torch::nn::Sequential();
  mlp->push_back(torch::nn::Linear(3 * width, width));
  mlp->push_back(torch::nn::ReLU());
  if (dropout) mlp->push_back(torch::nn::Dropout(dropout_probability));
  mlp->push_back(torch::nn::Linear(width, width));
  mlp->push_back(torch::nn::ReLU());
  if (dropout) mlp->push_back(torch::nn::Dropout(dropout_probability));
  mlp->push_back(torch::nn::Linear(width, width));
  mlp = register_module("mlp", mlp);
}

torch::Tensor DiffusionNetBlockImpl::forward(const torch::Tensor& x, const OperatorTensors& ops) {
  const torch::Tensor x_diffused = diffusion(x, ops);
  const torch::Tensor g = gradient_features(x_diffused, ops);
  return x + mlp->forward(torch::cat({x, x_diffused, g}, 1));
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
