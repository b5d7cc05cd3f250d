#include "crush/analysis/psd_recipe.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "crush/analysis/averages.h"

namespace crush::analysis {
namespace {

Status check_recipe(const PsdRecipe& recipe) {
  if (!(recipe.x_min > 0.0 && recipe.x_min < 1.0))
    return Error::invalid_argument("x_min: must be in (0, 1), got " + std::to_string(recipe.x_min));
  if (recipe.grid_points < 2)
    return Error::invalid_argument("grid_points: must be >= 2");
  if (recipe.bin_count < 1)
    return Error::invalid_argument("bin_count: must be >= 1");
  if (!(recipe.tail_x_min > 0.0 && recipe.tail_x_min <= 1.0))
    return Error::invalid_argument("tail_x_min: must be in (0, 1]");
  return Status::Ok();
}

std::string fragments_text(int count) {
  return std::to_string(count) + (count == 1 ? " fragment" : " fragments");
}

std::string shortest(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

// The log-normal CDF fitted to the mean CVF read at every fragment's x >= x_min (each
// realization's CVF is exact at its own fragments), so the fit does not depend on the reporting
// grid: with one realization it is the fit to its raw CVF.
Result<LogNormalCdfFit> fit_to_mean_cvf(std::span<const std::vector<SizeSample>> realizations,
                                        std::vector<double> pooled_x, const PsdRecipe& recipe) {
  std::sort(pooled_x.begin(), pooled_x.end());
  pooled_x.erase(std::unique(pooled_x.begin(), pooled_x.end()), pooled_x.end());
  pooled_x.erase(pooled_x.begin(),
                 std::lower_bound(pooled_x.begin(), pooled_x.end(), recipe.x_min));
  std::vector<std::vector<double>> curves;
  for (const std::vector<SizeSample>& sample : realizations) {
    Result<CumulativeVolumeFraction> cvf = cumulative_volume_fraction(sample);
    if (!cvf)
      return cvf.error();
    Result<std::vector<double>> curve = resample_cvf(cvf->x, cvf->fraction, pooled_x);
    if (!curve)
      return curve.error();
    curves.push_back(std::move(*curve));
  }
  Result<PointwiseStatistics> mean = pointwise_statistics(curves);
  if (!mean)
    return mean.error();
  return fit_log_normal_cdf(pooled_x, mean->mean);
}

}  // namespace

Result<PsdMeasurement> measure_psd(std::span<const std::vector<SizeSample>> realizations,
                                   const PsdRecipe& recipe) {
  if (Status valid = check_recipe(recipe); !valid)
    return valid.error();
  if (realizations.empty())
    return Error::invalid_argument("realizations: need at least one");
  Result<std::vector<double>> grid = geometric_grid(recipe.x_min, 1.0, recipe.grid_points);
  if (!grid)
    return grid.error();

  PsdMeasurement m;
  m.realizations = static_cast<int>(realizations.size());
  std::vector<std::vector<double>> curves;
  std::vector<SizeSample> pooled;  // (x, V) over all realizations
  std::vector<double> pooled_x;
  for (const std::vector<SizeSample>& sample : realizations) {
    Result<CumulativeVolumeFraction> cvf = cumulative_volume_fraction(sample);
    if (!cvf)
      return cvf.error();
    Result<std::vector<double>> curve = resample_cvf(cvf->x, cvf->fraction, *grid);
    if (!curve)
      return curve.error();
    curves.push_back(std::move(*curve));
    for (const SizeSample& s : sample) {
      const double x = s.diameter / cvf->reference_diameter;
      pooled.push_back({x, s.volume});
      pooled_x.push_back(x);
      m.log_normal_fragments += x >= recipe.x_min;
      m.power_law_fragments += x >= recipe.tail_x_min;
    }
  }
  m.fragments = static_cast<int>(pooled.size());
  Result<PointwiseStatistics> statistics = pointwise_statistics(curves);
  if (!statistics)
    return statistics.error();
  m.x = *grid;
  m.cvf_mean = std::move(statistics->mean);
  m.cvf_sd = std::move(statistics->standard_deviation);

  LogBins bins;
  bins.x_min = recipe.x_min;
  bins.bin_count = recipe.bin_count;
  if (Result<BinnedDensity> density = log_binned_density(pooled, bins, 1.0); density)
    m.density = std::move(*density);
  if (Result<LogNormalCdfFit> fit = fit_to_mean_cvf(realizations, pooled_x, recipe); fit)
    m.log_normal = *fit;
  if (Result<PowerLawFit> tail = fit_power_law_tail(pooled_x, recipe.tail_x_min); tail)
    m.power_law = *tail;
  m.log_normal_meaningful =
      m.log_normal && m.log_normal_fragments >= recipe.min_log_normal_fragments;
  m.power_law_meaningful = m.power_law && m.power_law_fragments >= recipe.min_power_law_fragments;
  return m;
}

std::vector<std::string> fit_warnings(const PsdMeasurement& m, const PsdRecipe& recipe) {
  std::vector<std::string> warnings;
  if (!m.log_normal_meaningful) {
    warnings.push_back("log-normal fit: " + fragments_text(m.log_normal_fragments) +
                       " with d/d_max >= " + shortest(recipe.x_min) +
                       (m.log_normal ? ", fewer than the " +
                                           std::to_string(recipe.min_log_normal_fragments) +
                                           " a fit needs; mu and sigma are not meaningful"
                                     : "; no fit (every fragment has one size)"));
  }
  if (!m.power_law_meaningful) {
    warnings.push_back("power-law tail: " + fragments_text(m.power_law_fragments) +
                       " with d/d_max >= " + shortest(recipe.tail_x_min) +
                       (m.power_law
                            ? ", fewer than the " + std::to_string(recipe.min_power_law_fragments) +
                                  " a fit needs; alpha is not meaningful"
                            : "; no fit"));
  }
  return warnings;
}

}  // namespace crush::analysis
