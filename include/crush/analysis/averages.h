// Averages over realizations (the paper averages 90 single-grain and 10 packed-bed runs): curves
// resampled onto a common grid, then the pointwise mean and standard deviation.
#pragma once

#include <span>
#include <vector>

#include "crush/common/result.h"

namespace crush::analysis {

struct ScalarStatistics {
  double mean = 0.0;
  double standard_deviation = 0.0;  // sample (1 / (n - 1)); 0 for a single value
  int count = 0;
};

// Error if `values` is empty or holds a non-finite value.
Result<ScalarStatistics> scalar_statistics(std::span<const double> values);

struct PointwiseStatistics {
  std::vector<double> mean;                // per grid point
  std::vector<double> standard_deviation;  // sample (1 / (n - 1)); 0 for a single curve
  int realizations = 0;
};

// Error if `curves` is empty, the curves differ in length, or a value is not finite.
Result<PointwiseStatistics> pointwise_statistics(std::span<const std::vector<double>> curves);

// point_count points x_min q^k, q = (x_max / x_min)^(1 / (point_count - 1)), the last = x_max.
// Error unless 0 < x_min < x_max and point_count >= 2.
Result<std::vector<double>> geometric_grid(double x_min, double x_max, int point_count);

// A CVF (x_i, cvf_i) read at `grid` by linear interpolation in ln x: 0 below x_1 (no volume below
// the smallest fragment), 1 above x_n, and at a tie of x the last (top) value of the step.
// Error if lengths differ or are 0, x not > 0 or not non-decreasing, or a grid point not > 0.
Result<std::vector<double>> resample_cvf(std::span<const double> x, std::span<const double> cvf,
                                         std::span<const double> grid);

}  // namespace crush::analysis
