#include "crush/analysis/collapse_recipe.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "crush/analysis/averages.h"

namespace crush::analysis {
namespace {

// The length common to every curve: the largest fragment of all the snapshots.
Result<double> common_diameter(std::span<const std::vector<CollapseSnapshot>> targets,
                               int realizations) {
  double largest = 0.0;
  for (const std::vector<CollapseSnapshot>& target : targets) {
    for (const CollapseSnapshot& s : target) {
      if (s.realization < 0 || s.realization >= realizations) {
        return Error::invalid_argument("realization: must be in [0, " +
                                       std::to_string(realizations) + "), got " +
                                       std::to_string(s.realization));
      }
      if (!(std::isfinite(s.plate_height) && s.plate_height > 0.0))
        return Error::invalid_argument("plate_height: must be > 0 and finite");
      if (s.sizes.empty())
        return Error::invalid_argument("sizes: a snapshot holds no fragment");
      for (const SizeSample& size : s.sizes)
        largest = std::max(largest, size.diameter);
    }
  }
  return largest;
}

// The snapshot's CVF of d / diameter on the grid.
Result<std::vector<double>> curve_of(const CollapseSnapshot& s, double diameter,
                                     std::span<const double> grid) {
  Result<CumulativeVolumeFraction> cvf = cumulative_volume_fraction(s.sizes, diameter);
  if (!cvf)
    return cvf.error();
  return resample_cvf(cvf->x, cvf->fraction, grid);
}

}  // namespace

Result<CollapseMeasurement> measure_collapse(
    std::span<const std::vector<CollapseSnapshot>> targets, int realizations,
    const PsdRecipe& recipe, const CollapseSettings& settings) {
  if (realizations < 1)
    return Error::invalid_argument("realizations: need at least one");
  Result<std::vector<double>> grid = geometric_grid(recipe.x_min, 1.0, recipe.grid_points);
  if (!grid)
    return grid.error();
  Result<double> diameter = common_diameter(targets, realizations);
  if (!diameter)
    return diameter.error();

  CollapseMeasurement m;
  m.realizations = realizations;
  std::vector<CollapseCurve> pooled;
  std::vector<std::vector<CollapseCurve>> own(static_cast<std::size_t>(realizations));
  for (const std::vector<CollapseSnapshot>& target : targets) {
    m.snapshots_per_target.push_back(static_cast<int>(target.size()));
    if (target.empty()) {
      m.mean_plate_heights.push_back(0.0);
      continue;
    }
    std::vector<std::vector<double>> curves;
    double height = 0.0;
    for (const CollapseSnapshot& s : target) {
      Result<std::vector<double>> curve = curve_of(s, *diameter, *grid);
      if (!curve)
        return curve.error();
      own[static_cast<std::size_t>(s.realization)].push_back({s.plate_height, *grid, *curve});
      curves.push_back(std::move(*curve));
      height += s.plate_height / static_cast<double>(target.size());
    }
    Result<PointwiseStatistics> mean = pointwise_statistics(curves);
    if (!mean)
      return mean.error();
    m.mean_plate_heights.push_back(height);
    pooled.push_back({height, *grid, std::move(mean->mean)});
  }
  Result<CollapseFit> fit = fit_collapse_exponent(pooled, settings);
  if (!fit)
    return fit.error();
  m.pooled = *fit;

  std::vector<double> gammas;
  for (const std::vector<CollapseCurve>& curves : own) {
    std::optional<double> gamma;
    if (curves.size() >= 2) {
      if (Result<CollapseFit> one = fit_collapse_exponent(curves, settings); one)
        gamma = one->gamma;
    }
    m.gammas.push_back(gamma);
    if (gamma)
      gammas.push_back(*gamma);
  }
  m.realizations_fitted = static_cast<int>(gammas.size());
  if (Result<ScalarStatistics> s = scalar_statistics(gammas); s) {
    m.gamma_mean = s->mean;
    m.gamma_sd = s->standard_deviation;
  }
  return m;
}

}  // namespace crush::analysis
