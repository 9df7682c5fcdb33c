#include "core/nn/fast_dropout.h"

#include <gtest/gtest.h>

namespace meshae::nn {
namespace {

TEST(FastDropoutTest, ZeroesTheRequestedFractionAndScalesTheRest) {
  for (double p : {0.1, 0.5, 0.8}) {
    FastDropout dropout(p);
    dropout->train();
    torch::manual_seed(1);
    const torch::Tensor x = torch::ones({1000, 200});
    const torch::Tensor y = dropout(x);
    const double zeros = y.eq(0).to(torch::kFloat64).mean().item<double>();
    // 200k Bernoulli(p) samples: the standard deviation of the fraction is below 0.0012.
    EXPECT_NEAR(zeros, p, 0.006) << p;
    const torch::Tensor kept = y.masked_select(y.ne(0));
    EXPECT_TRUE(torch::allclose(kept, torch::full_like(kept, 1.0 / (1.0 - p)))) << p;
    EXPECT_NEAR(y.mean().item<double>(), 1.0, 0.02) << "the expectation is preserved, p " << p;
  }
}

TEST(FastDropoutTest, EvalModeAndZeroProbabilityPassThrough) {
  const torch::Tensor x = torch::randn({50, 8});
  FastDropout dropout(0.5);
  dropout->eval();
  EXPECT_TRUE(torch::equal(dropout(x), x));
  FastDropout none(0.0);
  none->train();
  EXPECT_TRUE(torch::equal(none(x), x));
  EXPECT_THROW(FastDropout(1.0), std::invalid_argument);
  EXPECT_THROW(FastDropout(-0.1), std::invalid_argument);
}

TEST(FastDropoutTest, MasksFollowTheSeedAndDifferBetweenCalls) {
  FastDropout dropout(0.5);
  dropout->train();
  const torch::Tensor x = torch::ones({100, 64});
  torch::manual_seed(7);
  const torch::Tensor first = dropout(x), second = dropout(x);
  torch::manual_seed(7);
  const torch::Tensor again = dropout(x);
  EXPECT_TRUE(torch::equal(first, again)) << "torch::manual_seed makes masks reproducible";
  EXPECT_FALSE(torch::equal(first, second)) << "each call draws a new mask";
  // Neighbouring elements and neighbouring seeds are not correlated in any obvious way.
  const torch::Tensor a = DropoutMask(x, 0.5, 11).ne(0).to(torch::kFloat64).flatten();
  const torch::Tensor b = DropoutMask(x, 0.5, 12).ne(0).to(torch::kFloat64).flatten();
  const double agree = a.eq(b).to(torch::kFloat64).mean().item<double>();
  EXPECT_NEAR(agree, 0.5, 0.03);
  const double neighbours = a.slice(0, 1).eq(a.slice(0, 0, -1)).to(torch::kFloat64).mean().item<double>();
  EXPECT_NEAR(neighbours, 0.5, 0.03);
}

TEST(FastDropoutTest, GradientIsTheMask) {
  FastDropout dropout(0.3);
  dropout->train();
  torch::manual_seed(3);
  const torch::Tensor x = torch::randn({40, 16}).requires_grad_(true);
  const torch::Tensor y = dropout(x);
  y.sum().backward();
  // Where the output kept x (scaled), the gradient is the scale; where it dropped x, zero.
  const torch::Tensor expected = torch::where(y.ne(0), torch::full_like(y, 1.0 / 0.7), torch::zeros_like(y));
  EXPECT_TRUE(torch::allclose(x.grad(), expected));
}

}  // namespace
}  // namespace meshae::nn
