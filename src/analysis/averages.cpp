#include "crush/analysis/averages.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace crush::analysis {

Result<ScalarStatistics> scalar_statistics(std::span<const double> values) {
  if (values.empty())
    return Error::invalid_argument("values: empty");
  double sum = 0.0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i]))
      return Error::invalid_argument("values[" + std::to_string(i) + "] is not finite");
    sum += values[i];
  }
  ScalarStatistics statistics;
  statistics.count = static_cast<int>(values.size());
  statistics.mean = sum / static_cast<double>(values.size());
  if (values.size() > 1) {
    double squares = 0.0;
    for (double v : values)
      squares += (v - statistics.mean) * (v - statistics.mean);
    statistics.standard_deviation = std::sqrt(squares / static_cast<double>(values.size() - 1));
  }
  return statistics;
}

Result<PointwiseStatistics> pointwise_statistics(std::span<const std::vector<double>> curves) {
  if (curves.empty())
    return Error::invalid_argument("curves: empty");
  const std::size_t points = curves.front().size();
  for (std::size_t k = 0; k < curves.size(); ++k) {
    if (curves[k].size() != points)
      return Error::invalid_argument("curves[" + std::to_string(k) + "] has " +
                                     std::to_string(curves[k].size()) + " points, curves[0] has " +
                                     std::to_string(points));
    for (std::size_t i = 0; i < points; ++i)
      if (!std::isfinite(curves[k][i]))
        return Error::invalid_argument("curves[" + std::to_string(k) + "][" + std::to_string(i) +
                                       "] is not finite");
  }
  const double n = static_cast<double>(curves.size());
  PointwiseStatistics statistics;
  statistics.realizations = static_cast<int>(curves.size());
  statistics.mean.assign(points, 0.0);
  statistics.standard_deviation.assign(points, 0.0);
  for (std::size_t i = 0; i < points; ++i) {
    double sum = 0.0;
    for (const std::vector<double>& curve : curves)
      sum += curve[i];
    const double mean = sum / n;
    statistics.mean[i] = mean;
    if (curves.size() > 1) {
      double squares = 0.0;
      for (const std::vector<double>& curve : curves)
        squares += (curve[i] - mean) * (curve[i] - mean);
      statistics.standard_deviation[i] = std::sqrt(squares / (n - 1.0));
    }
  }
  return statistics;
}

Result<std::vector<double>> geometric_grid(double x_min, double x_max, int point_count) {
  if (!(x_min > 0.0) || !(x_max > x_min) || !std::isfinite(x_max))
    return Error::invalid_argument("geometric_grid: need 0 < x_min < x_max, got x_min = " +
                                   std::to_string(x_min) + ", x_max = " + std::to_string(x_max));
  if (point_count < 2)
    return Error::invalid_argument("point_count must be >= 2, got " + std::to_string(point_count));
  std::vector<double> grid(static_cast<std::size_t>(point_count));
  const double log_lo = std::log(x_min);
  const double step = (std::log(x_max) - log_lo) / static_cast<double>(point_count - 1);
  for (std::size_t k = 0; k < grid.size(); ++k)
    grid[k] = std::exp(log_lo + step * static_cast<double>(k));
  grid.front() = x_min;
  grid.back() = x_max;
  return grid;
}

Result<std::vector<double>> resample_cvf(std::span<const double> x, std::span<const double> cvf,
                                         std::span<const double> grid) {
  if (x.empty())
    return Error::invalid_argument("x: empty");
  if (cvf.size() != x.size())
    return Error::invalid_argument("cvf has " + std::to_string(cvf.size()) + " values, x has " +
                                   std::to_string(x.size()));
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!(x[i] > 0.0) || !std::isfinite(x[i]))
      return Error::invalid_argument("x[" + std::to_string(i) + "] must be > 0, got " +
                                     std::to_string(x[i]));
    if (i > 0 && x[i] < x[i - 1])
      return Error::invalid_argument("x must be non-decreasing; x[" + std::to_string(i) + "] < x[" +
                                     std::to_string(i - 1) + "]");
    if (!std::isfinite(cvf[i]))
      return Error::invalid_argument("cvf[" + std::to_string(i) + "] is not finite");
  }
  std::vector<double> values(grid.size());
  for (std::size_t k = 0; k < grid.size(); ++k) {
    const double g = grid[k];
    if (!(g > 0.0))
      return Error::invalid_argument("grid[" + std::to_string(k) + "] must be > 0, got " +
                                     std::to_string(g));
    const auto upper = std::upper_bound(x.begin(), x.end(), g);
    const std::size_t j = static_cast<std::size_t>(upper - x.begin());
    if (j == 0) {
      values[k] = 0.0;
    } else if (j == x.size()) {
      values[k] = g == x.back() ? cvf.back() : 1.0;
    } else {
      // x[j-1] <= g < x[j]: linear in ln x.
      const double t = std::log(g / x[j - 1]) / std::log(x[j] / x[j - 1]);
      values[k] = cvf[j - 1] + t * (cvf[j] - cvf[j - 1]);
    }
  }
  return values;
}

}  // namespace crush::analysis
