// Log-normal samples drawn with a fixed seed, for tests of the PSD fits and recipes.
#pragma once

#include <cmath>
#include <vector>

#include "crush/analysis/fits.h"
#include "crush/common/random.h"

namespace crush::test {

// Standard normal deviate by the Marsaglia polar method.
inline double normal_deviate(Rng& rng) {
  for (;;) {
    const double u = rng.uniform(-1.0, 1.0), v = rng.uniform(-1.0, 1.0);
    const double s = u * u + v * v;
    if (s > 0.0 && s < 1.0)
      return u * std::sqrt(-2.0 * std::log(s) / s);
  }
}

inline std::vector<double> log_normal_sample(Rng& rng, const analysis::LogNormal& distribution,
                                             int n) {
  std::vector<double> sample(static_cast<std::size_t>(n));
  for (double& x : sample)
    x = std::exp(distribution.mu + distribution.sigma * normal_deviate(rng));
  return sample;
}

}  // namespace crush::test
