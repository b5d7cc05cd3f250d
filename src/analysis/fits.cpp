#include "crush/analysis/fits.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "crush/analysis/averages.h"

namespace crush::analysis {
namespace {

std::string index_name(const char* name, std::size_t i) {
  return std::string(name) + "[" + std::to_string(i) + "]";
}

Status check_positive(std::span<const double> values, const char* name) {
  for (std::size_t i = 0; i < values.size(); ++i)
    if (!(values[i] > 0.0) || !std::isfinite(values[i]))
      return Error::invalid_argument(index_name(name, i) + " must be > 0, got " +
                                     std::to_string(values[i]));
  return Status::Ok();
}

double standard_normal_cdf(double z) {
  return 0.5 * std::erfc(-z / std::numbers::sqrt2);
}

double standard_normal_pdf(double z) {
  return std::exp(-0.5 * z * z) / std::sqrt(2.0 * std::numbers::pi);
}

// Ordinary least squares y = a + b x; standard error of b from the residuals (n > 2).
struct LineFit {
  double intercept = 0.0;
  double slope = 0.0;
  double slope_standard_error = 0.0;
};

LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y) {
  const double n = static_cast<double>(x.size());
  double mx = 0.0, my = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    mx += x[i];
    my += y[i];
  }
  mx /= n;
  my /= n;
  double sxx = 0.0, sxy = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
  }
  LineFit line;
  line.slope = sxy / sxx;
  line.intercept = my - line.slope * mx;
  double ssr = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double r = y[i] - line.intercept - line.slope * x[i];
    ssr += r * r;
  }
  line.slope_standard_error = n > 2.0 ? std::sqrt(ssr / (n - 2.0) / sxx) : 0.0;
  return line;
}

Status check_curve(std::span<const double> x, std::span<const double> cvf,
                   const std::string& name) {
  if (x.size() != cvf.size())
    return Error::invalid_argument(name + ".cvf has " + std::to_string(cvf.size()) + " values, " +
                                   name + ".x has " + std::to_string(x.size()));
  if (x.empty())
    return Error::invalid_argument(name + ".x: empty");
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!(x[i] > 0.0) || !std::isfinite(x[i]))
      return Error::invalid_argument(name + ".x[" + std::to_string(i) + "] must be > 0, got " +
                                     std::to_string(x[i]));
    if (!(cvf[i] >= 0.0 && cvf[i] <= 1.0))
      return Error::invalid_argument(name + ".cvf[" + std::to_string(i) +
                                     "] must be in [0, 1], got " + std::to_string(cvf[i]));
    if (i > 0 && (x[i] < x[i - 1] || cvf[i] < cvf[i - 1]))
      return Error::invalid_argument(name + ": x and cvf must be non-decreasing (at index " +
                                     std::to_string(i) + ")");
  }
  return Status::Ok();
}

double spread_unchecked(std::span<const CollapseCurve> curves, double gamma, int grid_points) {
  double lo = INFINITY, hi = -INFINITY;
  std::vector<double> shift(curves.size());
  for (std::size_t k = 0; k < curves.size(); ++k) {
    shift[k] = gamma * std::log(curves[k].plate_height);  // ln y = ln x - gamma ln h
    lo = std::min(lo, std::log(curves[k].x.front()) - shift[k]);
    hi = std::max(hi, std::log(curves[k].x.back()) - shift[k]);
  }
  const std::size_t points = static_cast<std::size_t>(grid_points);
  std::vector<double> mean(points, 0.0), squares(points, 0.0), x_at(points);
  std::vector<std::vector<double>> values(curves.size());
  for (std::size_t k = 0; k < curves.size(); ++k) {
    for (std::size_t i = 0; i < points; ++i) {
      const double log_y =
          lo + (hi - lo) * static_cast<double>(i) / static_cast<double>(points - 1);
      x_at[i] = std::exp(log_y + shift[k]);
    }
    values[k] = std::move(resample_cvf(curves[k].x, curves[k].cvf, x_at)).value();
    for (std::size_t i = 0; i < points; ++i)
      mean[i] += values[k][i] / static_cast<double>(curves.size());
  }
  double spread = 0.0;
  for (std::size_t i = 0; i < points; ++i) {
    double variance = 0.0;
    for (std::size_t k = 0; k < curves.size(); ++k)
      variance += (values[k][i] - mean[i]) * (values[k][i] - mean[i]);
    spread += variance / static_cast<double>(curves.size());
  }
  return spread / static_cast<double>(points);
}

Status check_collapse_curves(std::span<const CollapseCurve> curves) {
  if (curves.size() < 2)
    return Error::invalid_argument("curves: need at least 2, got " + std::to_string(curves.size()));
  for (std::size_t k = 0; k < curves.size(); ++k) {
    const std::string name = index_name("curves", k);
    if (!(curves[k].plate_height > 0.0) || !std::isfinite(curves[k].plate_height))
      return Error::invalid_argument(name + ".plate_height must be > 0, got " +
                                     std::to_string(curves[k].plate_height));
    if (Status status = check_curve(curves[k].x, curves[k].cvf, name); !status)
      return status;
  }
  return Status::Ok();
}

}  // namespace

double log_normal_cdf(double x, const LogNormal& distribution) {
  if (!(x > 0.0))
    return 0.0;
  return standard_normal_cdf((std::log(x) - distribution.mu) / distribution.sigma);
}

double log_normal_pdf(double x, const LogNormal& distribution) {
  if (!(x > 0.0))
    return 0.0;
  const double z = (std::log(x) - distribution.mu) / distribution.sigma;
  return standard_normal_pdf(z) / (x * distribution.sigma);
}

Result<LogNormal> fit_log_normal(std::span<const double> sample) {
  const std::vector<double> weights(sample.size(), 1.0);
  return fit_log_normal_weighted(sample, weights);
}

Result<LogNormal> fit_log_normal_weighted(std::span<const double> sample,
                                          std::span<const double> weights) {
  if (sample.size() < 2)
    return Error::invalid_argument("sample: need at least 2 values, got " +
                                   std::to_string(sample.size()));
  if (weights.size() != sample.size())
    return Error::invalid_argument("weights has " + std::to_string(weights.size()) +
                                   " values, sample has " + std::to_string(sample.size()));
  if (Status status = check_positive(sample, "sample"); !status)
    return status.error();
  double total = 0.0, sum = 0.0;
  for (std::size_t i = 0; i < sample.size(); ++i) {
    if (!(weights[i] >= 0.0) || !std::isfinite(weights[i]))
      return Error::invalid_argument(index_name("weights", i) + " must be >= 0, got " +
                                     std::to_string(weights[i]));
    total += weights[i];
    sum += weights[i] * std::log(sample[i]);
  }
  if (!(total > 0.0))
    return Error::invalid_argument("weights: sum must be > 0");
  LogNormal fit;
  fit.mu = sum / total;
  double squares = 0.0;
  for (std::size_t i = 0; i < sample.size(); ++i) {
    const double r = std::log(sample[i]) - fit.mu;
    squares += weights[i] * r * r;
  }
  fit.sigma = std::sqrt(squares / total);
  if (!(fit.sigma > 0.0))
    return Error::invalid_argument("sample: all (weighted) values are equal; sigma is undefined");
  return fit;
}

Result<LogNormalCdfFit> fit_log_normal_cdf(std::span<const double> x, std::span<const double> cvf) {
  if (x.size() < 3)
    return Error::invalid_argument("x: need at least 3 points, got " + std::to_string(x.size()));
  if (Status status = check_curve(x, cvf, "curve"); !status)
    return status.error();
  if (x.front() == x.back())
    return Error::invalid_argument("x: all points are equal; sigma is undefined");

  // Start: moments of ln x weighted by the increments of cvf (the volume fractions of a CVF).
  double mass = 0.0, sum = 0.0, previous = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double weight = cvf[i] - previous;
    previous = cvf[i];
    mass += weight;
    sum += weight * std::log(x[i]);
  }
  double mu = mass > 0.0 ? sum / mass : 0.5 * (std::log(x.front()) + std::log(x.back()));
  double squares = 0.0;
  previous = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double r = std::log(x[i]) - mu;
    squares += (cvf[i] - previous) * r * r;
    previous = cvf[i];
  }
  double sigma = mass > 0.0 ? std::sqrt(squares / mass) : 0.0;
  if (!(sigma > 0.0))
    sigma = 0.25 * (std::log(x.back()) - std::log(x.front()));

  // Levenberg-Marquardt on p = (mu, s = ln sigma); r_i = Phi(z_i) - cvf_i, z = (ln x - mu) / sigma,
  // dr/dmu = -phi(z) / sigma, dr/ds = -phi(z) z.
  auto cost_of = [&](double m, double s) {
    double cost = 0.0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      const double r = standard_normal_cdf((std::log(x[i]) - m) / s) - cvf[i];
      cost += r * r;
    }
    return cost;
  };
  double log_sigma = std::log(sigma);
  double cost = cost_of(mu, sigma);
  double damping = 1e-3;
  int iterations = 0;
  for (; iterations < 200; ++iterations) {
    double a11 = 0.0, a12 = 0.0, a22 = 0.0, g1 = 0.0, g2 = 0.0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      const double z = (std::log(x[i]) - mu) / sigma;
      const double r = standard_normal_cdf(z) - cvf[i];
      const double j1 = -standard_normal_pdf(z) / sigma;
      const double j2 = -standard_normal_pdf(z) * z;
      a11 += j1 * j1;
      a12 += j1 * j2;
      a22 += j2 * j2;
      g1 += j1 * r;
      g2 += j2 * r;
    }
    bool accepted = false;
    double step_norm = 0.0;
    for (int attempt = 0; attempt < 30 && !accepted; ++attempt) {
      const double b11 = a11 * (1.0 + damping), b22 = a22 * (1.0 + damping);
      const double det = b11 * b22 - a12 * a12;
      if (!(det > 0.0)) {
        damping *= 10.0;
        continue;
      }
      const double d_mu = -(b22 * g1 - a12 * g2) / det;
      const double d_s = -(b11 * g2 - a12 * g1) / det;
      const double trial = cost_of(mu + d_mu, std::exp(log_sigma + d_s));
      if (trial <= cost) {
        mu += d_mu;
        log_sigma += d_s;
        sigma = std::exp(log_sigma);
        step_norm = std::abs(d_mu) + std::abs(d_s);
        cost = trial;
        damping = std::max(damping * 0.3, 1e-12);
        accepted = true;
      } else {
        damping *= 10.0;
      }
    }
    if (!accepted || step_norm < 1e-12)
      break;
  }
  if (!std::isfinite(mu) || !std::isfinite(sigma))
    return Error::internal("fit_log_normal_cdf: the fit diverged");
  LogNormalCdfFit fit;
  fit.parameters = {mu, sigma};
  fit.residual_rms = std::sqrt(cost / static_cast<double>(x.size()));
  fit.iterations = iterations;
  return fit;
}

Result<PowerLawFit> fit_power_law_tail(std::span<const double> sample, double x_min) {
  if (!(x_min > 0.0) || !std::isfinite(x_min))
    return Error::invalid_argument("x_min must be > 0, got " + std::to_string(x_min));
  if (Status status = check_positive(sample, "sample"); !status)
    return status.error();
  int n = 0;
  double log_sum = 0.0;
  for (double x : sample) {
    if (x >= x_min) {
      ++n;
      log_sum += std::log(x / x_min);
    }
  }
  if (n < 2)
    return Error::invalid_argument("x_min = " + std::to_string(x_min) + ": " + std::to_string(n) +
                                   " of " + std::to_string(sample.size()) +
                                   " samples reach it, need at least 2");
  if (!(log_sum > 0.0))
    return Error::invalid_argument("sample: every value at or above x_min equals x_min");
  PowerLawFit fit;
  fit.x_min = x_min;
  fit.count = n;
  fit.alpha = 1.0 + n / log_sum;
  fit.standard_error = (fit.alpha - 1.0) / std::sqrt(static_cast<double>(n));
  return fit;
}

Result<PowerLawFit> fit_power_law_binned(std::span<const double> centres,
                                         std::span<const double> density, double x_min) {
  if (centres.size() != density.size())
    return Error::invalid_argument("density has " + std::to_string(density.size()) +
                                   " values, centres has " + std::to_string(centres.size()));
  if (!(x_min > 0.0) || !std::isfinite(x_min))
    return Error::invalid_argument("x_min must be > 0, got " + std::to_string(x_min));
  if (Status status = check_positive(centres, "centres"); !status)
    return status.error();
  std::vector<double> log_x, log_density;
  for (std::size_t i = 0; i < centres.size(); ++i) {
    if (centres[i] >= x_min && density[i] > 0.0 && std::isfinite(density[i])) {
      log_x.push_back(std::log(centres[i]));
      log_density.push_back(std::log(density[i]));
    }
  }
  if (log_x.size() < 3)
    return Error::invalid_argument("x_min = " + std::to_string(x_min) + ": " +
                                   std::to_string(log_x.size()) +
                                   " bins with positive density reach it, need at least 3");
  const LineFit line = fit_line(log_x, log_density);
  PowerLawFit fit;
  fit.x_min = x_min;
  fit.count = static_cast<int>(log_x.size());
  fit.alpha = -line.slope;
  fit.standard_error = line.slope_standard_error;
  return fit;
}

Result<ExponentialFit> fit_exponential(std::span<const double> x, std::span<const double> y,
                                       double x_lo, double x_hi) {
  if (x.size() != y.size())
    return Error::invalid_argument("y has " + std::to_string(y.size()) + " values, x has " +
                                   std::to_string(x.size()));
  if (!(x_lo <= x_hi))
    return Error::invalid_argument("x_lo = " + std::to_string(x_lo) +
                                   " must be <= x_hi = " + std::to_string(x_hi));
  std::vector<double> xs, log_y;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (x[i] >= x_lo && x[i] <= x_hi && y[i] > 0.0 && std::isfinite(y[i])) {
      xs.push_back(x[i]);
      log_y.push_back(std::log(y[i]));
    }
  }
  if (xs.size() < 3)
    return Error::invalid_argument("[x_lo, x_hi] = [" + std::to_string(x_lo) + ", " +
                                   std::to_string(x_hi) + "]: " + std::to_string(xs.size()) +
                                   " points with y > 0 in range, need at least 3");
  if (*std::max_element(xs.begin(), xs.end()) == *std::min_element(xs.begin(), xs.end()))
    return Error::invalid_argument("x: all points in range are equal; the rate is undefined");
  const LineFit line = fit_line(xs, log_y);
  ExponentialFit fit;
  fit.amplitude = std::exp(line.intercept);
  fit.rate = line.slope;
  fit.rate_standard_error = line.slope_standard_error;
  fit.count = static_cast<int>(xs.size());
  return fit;
}

Result<double> collapse_spread(std::span<const CollapseCurve> curves, double gamma,
                               int grid_points) {
  if (!std::isfinite(gamma))
    return Error::invalid_argument("gamma must be finite");
  if (grid_points < 2)
    return Error::invalid_argument("grid_points must be >= 2, got " + std::to_string(grid_points));
  if (Status status = check_collapse_curves(curves); !status)
    return status.error();
  return spread_unchecked(curves, gamma, grid_points);
}

Result<CollapseFit> fit_collapse_exponent(std::span<const CollapseCurve> curves,
                                          const CollapseSettings& settings) {
  if (!(settings.gamma_min < settings.gamma_max) || !std::isfinite(settings.gamma_min) ||
      !std::isfinite(settings.gamma_max))
    return Error::invalid_argument("settings: need gamma_min < gamma_max, got [" +
                                   std::to_string(settings.gamma_min) + ", " +
                                   std::to_string(settings.gamma_max) + "]");
  if (settings.grid_points < 2)
    return Error::invalid_argument("settings.grid_points must be >= 2, got " +
                                   std::to_string(settings.grid_points));
  if (settings.scan_points < 3)
    return Error::invalid_argument("settings.scan_points must be >= 3, got " +
                                   std::to_string(settings.scan_points));
  if (!(settings.tolerance > 0.0))
    return Error::invalid_argument("settings.tolerance must be > 0, got " +
                                   std::to_string(settings.tolerance));
  if (Status status = check_collapse_curves(curves); !status)
    return status.error();
  bool distinct = false;
  for (const CollapseCurve& curve : curves)
    distinct = distinct || curve.plate_height != curves.front().plate_height;
  if (!distinct)
    return Error::invalid_argument("curves: all plate heights are equal; gamma is undefined");

  auto spread = [&](double gamma) { return spread_unchecked(curves, gamma, settings.grid_points); };
  // Coarse scan brackets the minimum: [g_{j-1}, g_{j+1}] around the best scan point.
  const double step = (settings.gamma_max - settings.gamma_min) / (settings.scan_points - 1);
  int best = 0;
  double best_value = INFINITY;
  for (int j = 0; j < settings.scan_points; ++j) {
    const double value = spread(settings.gamma_min + step * j);
    if (value < best_value) {
      best_value = value;
      best = j;
    }
  }
  double a = settings.gamma_min + step * std::max(best - 1, 0);
  double b = settings.gamma_min + step * std::min(best + 1, settings.scan_points - 1);
  // Golden-section search (Press et al., Numerical Recipes, sec. 10.2).
  const double ratio = (std::sqrt(5.0) - 1.0) / 2.0;
  double c = b - ratio * (b - a), d = a + ratio * (b - a);
  double fc = spread(c), fd = spread(d);
  while (b - a > settings.tolerance) {
    if (fc < fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - ratio * (b - a);
      fc = spread(c);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + ratio * (b - a);
      fd = spread(d);
    }
  }
  CollapseFit fit;
  fit.gamma = 0.5 * (a + b);
  fit.spread = spread(fit.gamma);
  if (best_value < fit.spread) {  // the scan point itself (a minimum at the interval's end)
    fit.gamma = settings.gamma_min + step * best;
    fit.spread = best_value;
  }
  return fit;
}

}  // namespace crush::analysis
