// WeightAverage: the moving-average recurrence, copying the average into the parameters, and the archive round
// trip (including refusing an archive of another shape).
#include "core/nn/weight_average.h"

#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace meshae::nn {
namespace {

std::string Bytes(torch::serialize::OutputArchive& archive) {
  std::ostringstream out;
  archive.save_to(out);
  return out.str();
}

torch::serialize::InputArchive Read(const std::string& bytes) {
  std::istringstream in(bytes);
  torch::serialize::InputArchive archive;
  archive.load_from(in);
  return archive;
}

TEST(WeightAverageTest, FollowsTheRecurrenceAndCopiesIntoTheParameters) {
  torch::Tensor w = torch::full({2, 3}, 1.0).requires_grad_(true);
  torch::Tensor b = torch::full({3}, -2.0).requires_grad_(true);
  WeightAverage average({w, b}, 0.75);
  EXPECT_TRUE(torch::equal(average.average()[0], w.detach()));  // starts at the parameters
  {
    torch::NoGradGuard no_grad;
    w.fill_(5.0);
    b.fill_(2.0);
  }
  average.Update();  // 0.75 * 1 + 0.25 * 5 = 2; 0.75 * -2 + 0.25 * 2 = -1
  EXPECT_TRUE(torch::allclose(average.average()[0], torch::full({2, 3}, 2.0)));
  EXPECT_TRUE(torch::allclose(average.average()[1], torch::full({3}, -1.0)));
  average.Update();  // 0.75 * 2 + 0.25 * 5 = 2.75
  EXPECT_TRUE(torch::allclose(average.average()[0], torch::full({2, 3}, 2.75)));
  EXPECT_TRUE(torch::allclose(w.detach(), torch::full({2, 3}, 5.0)));  // the parameters are untouched

  average.CopyInto();
  EXPECT_TRUE(torch::allclose(w.detach(), torch::full({2, 3}, 2.75)));
  EXPECT_TRUE(w.requires_grad());  // still a trainable leaf
  {
    torch::NoGradGuard no_grad;
    w.fill_(9.0);
  }
  average.Reset();
  EXPECT_TRUE(torch::allclose(average.average()[0], torch::full({2, 3}, 9.0)));
}

TEST(WeightAverageTest, ArchiveRoundTripAndShapeMismatch) {
  torch::Tensor w = torch::randn({4, 2});
  WeightAverage saved({w}, 0.9);
  {
    torch::NoGradGuard no_grad;
    w.add_(1.0);
  }
  saved.Update();
  torch::serialize::OutputArchive out;
  saved.Save(out);
  const std::string bytes = Bytes(out);

  torch::Tensor other = torch::zeros({4, 2});
  WeightAverage loaded({other}, 0.9);
  torch::serialize::InputArchive in = Read(bytes);
  ASSERT_TRUE(loaded.Load(in));
  EXPECT_TRUE(torch::equal(loaded.average()[0], saved.average()[0]));

  torch::Tensor wrong = torch::zeros({3, 2});
  WeightAverage mismatched({wrong}, 0.9);
  torch::serialize::InputArchive again = Read(bytes);
  EXPECT_FALSE(mismatched.Load(again));
  EXPECT_TRUE(torch::equal(mismatched.average()[0], torch::zeros({3, 2})));  // unchanged

  torch::serialize::OutputArchive empty;
  torch::serialize::InputArchive nothing = Read(Bytes(empty));
  EXPECT_FALSE(loaded.Load(nothing));
}

}  // namespace
}  // namespace meshae::nn
