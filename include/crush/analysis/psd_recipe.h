// The one recipe that turns the fragment sizes of a snapshot, in one or several realizations,
// into the reported PSD and its fits. crushd run (one realization) and the service's
// GetDistribution (one job, or a study's realizations of one sweep value) both call
// measure_psd, so the same snapshot gives the same numbers wherever it is asked for.
//
// Recipe, for realizations k = 1..K with fragments (d_i, V_i):
//  1. x_i = d_i / d_max,k with d_max,k the largest fragment of realization k;
//  2. each realization's cumulative volume fraction resampled on a geometric grid over
//     [x_min, 1] (averages.h), then the pointwise mean and standard deviation over k;
//  3. number and volume densities on log bins over [x_min, 1] of all realizations' x;
//  4. log-normal: the CDF fitted by least squares to the mean CVF read at every fragment's
//     x >= x_min (fits.h), not on the reporting grid, whose steps would bias it; with one
//     realization this is the fit to its raw CVF;
//  5. power-law tail: maximum likelihood on the pooled x >= tail_x_min (fits.h).
// A fit is "meaningful" when its range holds at least the recipe's minimum of fragments: below
// it the numbers are still reported (with the count), but they say more about the few
// fragments than about a distribution.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <vector>

#include "crush/analysis/fits.h"
#include "crush/analysis/psd.h"

namespace crush::analysis {

struct PsdRecipe {
  double x_min = 1e-3;      // lowest d / d_max of the CVF grid and the density bins, in (0, 1)
  int grid_points = 300;    // CVF grid, geometric over [x_min, 1] (2.3 % steps), >= 2
  int bin_count = 20;       // log bins of the densities over [x_min, 1], >= 1
  double tail_x_min = 0.2;  // the power-law tail is x >= tail_x_min (the paper's 0.2 d_max)
  // Fewest fragments in a fit's range for it to be meaningful. Log-normal: 10 fragments with
  // x in [x_min, 1] (a two-parameter CDF through fewer steps fits any curve). Power law: 50 in
  // the tail, the rule of thumb of Clauset, Shalizi & Newman, SIAM Rev. 51 (2009), sec. 3.3;
  // the standard error (alpha - 1) / sqrt(n) assumes n is large.
  int min_log_normal_fragments = 10;
  int min_power_law_fragments = 50;
};

struct PsdMeasurement {
  int realizations = 0;
  int fragments = 0;                     // over all realizations
  std::vector<double> x;                 // the CVF grid, d / d_max
  std::vector<double> cvf_mean;          // per grid point
  std::vector<double> cvf_sd;            // sample standard deviation over realizations (0 for one)
  std::optional<BinnedDensity> density;  // absent if no fragment falls in [x_min, 1]

  std::optional<LogNormalCdfFit> log_normal;  // absent if the fit is undefined (one size)
  int log_normal_fragments = 0;               // fragments with x in [x_min, 1]
  bool log_normal_meaningful = false;         // a fit, and >= min_log_normal_fragments
  std::optional<PowerLawFit> power_law;       // absent with fewer than 2 tail fragments
  int power_law_fragments = 0;                // fragments with x >= tail_x_min
  bool power_law_meaningful = false;          // a fit, and >= min_power_law_fragments
};

// Error if `realizations` is empty, a realization is empty or has a diameter not > 0 or a total
// volume not > 0, or the recipe is out of range (the message names the setting).
Result<PsdMeasurement> measure_psd(std::span<const std::vector<SizeSample>> realizations,
                                   const PsdRecipe& recipe = {});

// One sentence per fit that is not meaningful, naming its fragment count and the minimum, e.g.
// "power-law tail: 3 fragments with d/d_max >= 0.2, fewer than the 50 a fit needs; alpha is
// not meaningful".
std::vector<std::string> fit_warnings(const PsdMeasurement& measurement,
                                      const PsdRecipe& recipe = {});

}  // namespace crush::analysis
