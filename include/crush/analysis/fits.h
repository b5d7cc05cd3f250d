// Fits of the paper's distributions: log-normal (single grain, sec. 3.1), power-law tail (packed
// bed, sec. 3.2), the data-collapse exponent gamma (sec. 3.1) and exponentials (coordination,
// sec. 3.2). All in double precision; x is dimensionless (d / d_max) unless stated.
#pragma once

#include <span>
#include <vector>

#include "crush/common/result.h"

namespace crush::analysis {

// ln x ~ N(mu, sigma^2).
struct LogNormal {
  double mu = 0.0;     // mean of ln x
  double sigma = 1.0;  // standard deviation of ln x, > 0
};

// F(x) = Phi((ln x - mu) / sigma) = erfc(-(ln x - mu) / (sigma sqrt 2)) / 2; 0 for x <= 0.
double log_normal_cdf(double x, const LogNormal& distribution);
// f(x) = exp(-(ln x - mu)^2 / (2 sigma^2)) / (x sigma sqrt(2 pi)); 0 for x <= 0.
double log_normal_pdf(double x, const LogNormal& distribution);

// Maximum likelihood on ln x: mu = <ln x>, sigma^2 = <(ln x - mu)^2> (the 1/n estimator).
// Error if fewer than 2 values, a value is not > 0, or all values are equal.
Result<LogNormal> fit_log_normal(std::span<const double> sample);
// Weighted maximum likelihood (e.g. volume-weighted: weights = fragment volumes):
// mu = sum w ln x / sum w, sigma^2 = sum w (ln x - mu)^2 / sum w. Weights >= 0, sum > 0.
Result<LogNormal> fit_log_normal_weighted(std::span<const double> sample,
                                          std::span<const double> weights);

struct LogNormalCdfFit {
  LogNormal parameters;
  double residual_rms = 0.0;  // sqrt(mean (F(x_i) - cvf_i)^2)
  int iterations = 0;
};

// Least squares of a log-normal CDF to a curve (x_i, cvf_i), e.g. a CVF (which is volume-weighted,
// as in the paper's fits): minimises sum_i (Phi((ln x_i - mu) / sigma) - cvf_i)^2 over (mu, sigma)
// by Levenberg-Marquardt on (mu, ln sigma), started from the moments of ln x weighted by the
// increments of cvf. Error if fewer than 3 points, lengths differ, x not > 0 or not
// non-decreasing, cvf outside [0, 1] or decreasing, or all x equal.
Result<LogNormalCdfFit> fit_log_normal_cdf(std::span<const double> x, std::span<const double> cvf);

// Power-law density p(x) ~ x^-alpha for x >= x_min.
struct PowerLawFit {
  double alpha = 0.0;
  double standard_error = 0.0;  // of alpha
  double x_min = 0.0;
  int count = 0;  // samples (or bins) used
};

// Maximum likelihood for continuous data (Clauset, Shalizi & Newman, SIAM Rev. 51 (2009), eqs.
// 3.1, 3.2): alpha = 1 + n / sum_{x_i >= x_min} ln(x_i / x_min), standard error (alpha - 1)/sqrt n.
// Error if x_min is not > 0, fewer than 2 samples reach x_min, or all of them equal x_min.
Result<PowerLawFit> fit_power_law_tail(std::span<const double> sample, double x_min);

// Least squares of ln density = a - alpha ln x over the bins with centre >= x_min and density > 0;
// standard error of the slope sqrt(SSR / (n - 2) / S_xx). Error if lengths differ or fewer than
// 3 such bins.
Result<PowerLawFit> fit_power_law_binned(std::span<const double> centres,
                                         std::span<const double> density, double x_min);

// y = amplitude exp(rate x).
struct ExponentialFit {
  double amplitude = 0.0;
  double rate = 0.0;                 // c (1 / unit of x)
  double rate_standard_error = 0.0;  // sqrt(SSR / (n - 2) / S_xx) of the ln y regression
  int count = 0;                     // points used
};

// Least squares of ln y = ln A + c x over the points with x_lo <= x <= x_hi and y > 0 (the paper
// fits <z>(d / d_max) on [0.3, 1]). Error if lengths differ, x_lo > x_hi, or fewer than 3 points.
Result<ExponentialFit> fit_exponential(std::span<const double> x, std::span<const double> y,
                                       double x_lo, double x_hi);

// A CVF measured at plate height h (length, > 0), for the data collapse.
struct CollapseCurve {
  double plate_height = 0.0;
  std::vector<double> x;    // d / d_max for a d_max common to all curves, > 0, non-decreasing
  std::vector<double> cvf;  // in [0, 1], non-decreasing
};

struct CollapseSettings {
  double gamma_min = 0.0;  // search interval of gamma
  double gamma_max = 3.0;
  int grid_points = 400;    // points of the common grid of ln(x h^-gamma), >= 2
  int scan_points = 61;     // coarse scan that brackets the minimum before golden section, >= 3
  double tolerance = 1e-5;  // on gamma, > 0
};

// Spread of the curves rescaled by y = x h^-gamma: the mean over a uniform grid of ln y spanning
// the union of the rescaled ranges of the variance (1/K) sum_k (F_k(y) - <F>(y))^2 across the K
// curves, each F_k read by linear interpolation in ln y (0 below its first point, 1 above its
// last). Error for fewer than 2 curves or a bad curve.
Result<double> collapse_spread(std::span<const CollapseCurve> curves, double gamma,
                               int grid_points = 400);

struct CollapseFit {
  double gamma = 0.0;
  double spread = 0.0;  // collapse_spread at gamma
};

// gamma minimising collapse_spread on [gamma_min, gamma_max]: a coarse scan brackets the
// minimum, golden-section search refines it. The paper finds gamma ~ 0.7 for the single grain.
// Error for bad settings or curves, or fewer than 2 distinct plate heights.
Result<CollapseFit> fit_collapse_exponent(std::span<const CollapseCurve> curves,
                                          const CollapseSettings& settings = {});

}  // namespace crush::analysis
