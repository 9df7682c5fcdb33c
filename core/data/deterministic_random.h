// Random numbers for generated data that must be byte-identical for a given seed on every platform.
// std::mt19937_64 is fully specified by the standard, but the <random> distributions are not (libstdc++ and libc++
// turn the same engine output into different doubles), so the conversions to uniform and normal variates are
// written out here.
#pragma once

#include <cstdint>
#include <random>

namespace meshae {

// SplitMix64 finaliser: decorrelates nearby seeds (seed, seed + 1, ...) before they reach an engine.
inline uint64_t MixBits(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// A seed for an independent stream derived from `seed`: e.g. one stream per shape and per purpose, so that
// generating shape 7 alone gives the same shape as generating the whole collection.
inline uint64_t DeriveSeed(uint64_t seed, uint64_t stream) { return MixBits(MixBits(seed) ^ MixBits(~stream)); }

class DeterministicRandom {
 public:
  explicit DeterministicRandom(uint64_t seed) : engine_(MixBits(seed)) {}

  uint64_t Bits() { return engine_(); }
  // Uniform in [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [lo, hi]; the modulo bias is below 2^-40 for the ranges used here.
  int UniformInt(int lo, int hi) {
    const uint64_t span = static_cast<uint64_t>(static_cast<int64_t>(hi) - lo) + 1;
    return lo + static_cast<int>(engine_() % span);
  }
 private:
  std::mt19937_64 engine_;
};

}  // namespace meshae
