// The one recipe for the data collapse of the paper's Fig. 3(c): the cumulative volume fractions
// of one or several realizations, taken at several plate heights h, collapse onto one curve when
// the size axis is rescaled by h^-gamma (the paper: gamma ~ 0.7 for the single grain). The service's
// GetCollapse and bench/scene_study both call measure_collapse.
//
// Recipe, for height targets t = 1..T and realizations k = 1..K with snapshots (h_tk, d_i, V_i):
//  1. one length D common to every curve: the largest fragment of all the snapshots. The
//     rescaling must see the sizes themselves shrink, so no curve is normalised by its own
//     d_max (that would remove the very shift the collapse measures); x_i = d_i / D;
//  2. each snapshot's CVF of x resampled on the PSD recipe's grid (psd_recipe.h);
//  3. pooled: per target, the pointwise mean over its realizations, at their mean plate height;
//     gamma of those T curves (fit_collapse_exponent, fits.h);
//  4. per realization: gamma of its own curves at its own plate heights, for each realization
//     with at least 2 distinct heights, and the mean and sample standard deviation of those.
#pragma once

#include <optional>
#include <span>
#include <vector>

#include "crush/analysis/fits.h"
#include "crush/analysis/psd.h"
#include "crush/analysis/psd_recipe.h"

namespace crush::analysis {

// One realization's snapshot at one height target.
struct CollapseSnapshot {
  int realization = 0;        // index in [0, realizations)
  double plate_height = 0.0;  // length, > 0: where the snapshot was taken
  std::vector<SizeSample> sizes;
};

struct CollapseMeasurement {
  int realizations = 0;
  CollapseFit pooled;                         // gamma of the mean curves
  std::vector<double> mean_plate_heights;     // per target, of its snapshots
  std::vector<int> snapshots_per_target;      // realizations that contributed to each target
  std::vector<std::optional<double>> gammas;  // per realization; nullopt: fewer than 2 heights
  int realizations_fitted = 0;                // realizations with a gamma of their own
  double gamma_mean = 0.0;                    // of the per-realization gammas (0 if none)
  double gamma_sd = 0.0;                      // sample sd (0 for fewer than 2)
};

// `targets[t]` holds the snapshots of target t (at most one per realization). Error if fewer
// than 2 targets have snapshots, their mean heights are not distinct, a snapshot is empty or
// out of range, or the recipe is out of range (the message names what).
Result<CollapseMeasurement> measure_collapse(
    std::span<const std::vector<CollapseSnapshot>> targets, int realizations,
    const PsdRecipe& recipe = {}, const CollapseSettings& settings = {});

}  // namespace crush::analysis
