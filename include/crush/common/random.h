// Rng: a small, portable pseudo-random generator (xoshiro256**, seeded by SplitMix64).
//
// Every random draw in crush goes through this class so that a seed gives the same bits on every
// run, compiler and standard library: <random>'s distributions are implementation-defined, so we
// build uniform doubles from raw bits ourselves and use only IEEE-exact operations (+, *, /, sqrt)
// on top of them. Reference: Blackman & Vigna, "Scrambled linear pseudorandom number generators",
// ACM TOMS 47 (2021).
#pragma once

#include <array>
#include <cstdint>

namespace crush {

class Rng {
 public:
  explicit Rng(std::uint64_t seed);

  std::uint64_t next_u64();
  // Uniform in [0, 1) with 53 random bits.
  double uniform();
  // Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [0, n) without modulo bias; n > 0.
  std::uint64_t below(std::uint64_t n);

  // The generator's state, for checkpoints.
  std::array<std::uint64_t, 4> state() const {
    return {state_[0], state_[1], state_[2], state_[3]};
  }
  void set_state(const std::array<std::uint64_t, 4>& state) {
    for (int k = 0; k < 4; ++k)
      state_[k] = state[k];
  }

 private:
  std::uint64_t state_[4];
};

}  // namespace crush
