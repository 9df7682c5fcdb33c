// The network inside a LearnedMatcher, for the code that trains it (core/service/matcher_kind.cc) and its tests;
// everything else uses the LibTorch-free core/model/learned_matcher.h.
#pragma once

#include "core/model/learned_matcher.h"
#include "core/model/matcher_network.h"

namespace meshae {

struct LearnedMatcher::Impl {
  // Inference only outside training (eval mode, no gradients): safe to share between threads.
  MatcherNetwork network{nullptr};
};

struct LearnedMatcherAccess {
  static MatcherNetwork& Network(LearnedMatcher& matcher) { return matcher.impl_->network; }
  static const MatcherNetwork& Network(const LearnedMatcher& matcher) { return matcher.impl_->network; }
};

}  // namespace meshae
