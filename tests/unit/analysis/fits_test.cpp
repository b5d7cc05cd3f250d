// Fits recover the parameters of synthetic samples drawn with a fixed seed: log-normal (maximum
// likelihood and least squares of the CDF), power-law tail, exponential, collapse exponent.
#include "crush/analysis/fits.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "crush/analysis/psd.h"
#include "crush/common/random.h"
#include "support/log_normal_sample.h"

namespace crush::analysis {
namespace {

using test::log_normal_sample;
using test::normal_deviate;

TEST(LogNormalFit, MaximumLikelihoodRecoversMuAndSigma) {
  Rng rng(20240501);
  const LogNormal truth{std::log(0.3), 0.45};
  const std::vector<double> sample = log_normal_sample(rng, truth, 20000);
  const Result<LogNormal> fit = fit_log_normal(sample);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_NEAR(fit->mu, truth.mu, 0.02 * std::abs(truth.mu));
  EXPECT_NEAR(fit->sigma, truth.sigma, 0.02 * truth.sigma);
}

TEST(LogNormalFit, VolumeWeightedFitShiftsMuByThreeSigmaSquared) {
  // With weights x^3 the weighted law of ln x is N(mu + 3 sigma^2, sigma^2).
  Rng rng(7);
  const LogNormal truth{std::log(0.2), 0.3};
  const std::vector<double> sample = log_normal_sample(rng, truth, 40000);
  std::vector<double> volume;
  for (double x : sample)
    volume.push_back(x * x * x);
  const Result<LogNormal> fit = fit_log_normal_weighted(sample, volume);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_NEAR(fit->mu, truth.mu + 3.0 * truth.sigma * truth.sigma, 0.02);
  EXPECT_NEAR(fit->sigma, truth.sigma, 0.02 * truth.sigma);
}

TEST(LogNormalFit, CdfAndPdfAreConsistent) {
  const LogNormal distribution{-1.0, 0.6};
  EXPECT_NEAR(log_normal_cdf(std::exp(-1.0), distribution), 0.5, 1e-15);
  EXPECT_EQ(log_normal_cdf(0.0, distribution), 0.0);
  EXPECT_EQ(log_normal_pdf(-1.0, distribution), 0.0);
  // dF/dx = f, by central differences.
  for (const double x : {0.1, 0.37, 1.2}) {
    const double h = 1e-6 * x;
    const double derivative =
        (log_normal_cdf(x + h, distribution) - log_normal_cdf(x - h, distribution)) / (2.0 * h);
    EXPECT_NEAR(derivative, log_normal_pdf(x, distribution), 1e-7);
  }
}

TEST(LogNormalFit, LeastSquaresCdfFitRecoversAnExactCurve) {
  const LogNormal truth{std::log(0.25), 0.5};
  std::vector<double> x, cvf;
  for (int i = 0; i < 60; ++i) {
    x.push_back(0.02 * std::pow(50.0, i / 59.0));
    cvf.push_back(log_normal_cdf(x.back(), truth));
  }
  const Result<LogNormalCdfFit> fit = fit_log_normal_cdf(x, cvf);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_NEAR(fit->parameters.mu, truth.mu, 1e-8);
  EXPECT_NEAR(fit->parameters.sigma, truth.sigma, 1e-8);
  EXPECT_LT(fit->residual_rms, 1e-10);
}

TEST(LogNormalFit, LeastSquaresCdfFitOfASampledCvfRecoversTheVolumeWeightedLaw) {
  // Equal volumes: the CVF is the empirical CDF of the sample.
  Rng rng(11);
  const LogNormal truth{std::log(0.3), 0.4};
  std::vector<SizeSample> samples;
  for (double d : log_normal_sample(rng, truth, 20000))
    samples.push_back({d, 1.0});
  const Result<CumulativeVolumeFraction> cvf = cumulative_volume_fraction(samples, 1.0);
  ASSERT_TRUE(cvf.ok());
  const Result<LogNormalCdfFit> fit = fit_log_normal_cdf(cvf->x, cvf->fraction);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_NEAR(fit->parameters.mu, truth.mu, 0.02 * std::abs(truth.mu));
  EXPECT_NEAR(fit->parameters.sigma, truth.sigma, 0.02 * truth.sigma);
}

TEST(LogNormalFit, BadInputIsAnErrorNamingTheArgument) {
  const std::vector<double> empty;
  EXPECT_FALSE(fit_log_normal(empty).ok());
  const std::vector<double> negative{0.1, -0.2, 0.3};
  const Result<LogNormal> fit = fit_log_normal(negative);
  ASSERT_FALSE(fit.ok());
  EXPECT_NE(fit.error().message.find("sample[1]"), std::string::npos);
  const std::vector<double> equal{0.5, 0.5, 0.5};
  EXPECT_FALSE(fit_log_normal(equal).ok());
  const std::vector<double> x{0.1, 0.2, 0.3}, decreasing{0.5, 0.4, 1.0};
  EXPECT_FALSE(fit_log_normal_cdf(x, decreasing).ok());
}

TEST(PowerLawFit, MaximumLikelihoodRecoversAlphaOfAParetoSample) {
  // Inverse CDF: x = x_min (1 - u)^(-1 / (alpha - 1)).
  Rng rng(99);
  const double alpha = 2.5, x_min = 0.2;
  std::vector<double> sample;
  for (int i = 0; i < 20000; ++i)
    sample.push_back(x_min * std::pow(1.0 - rng.uniform(), -1.0 / (alpha - 1.0)));
  // Values below x_min are ignored by the fit.
  for (int i = 0; i < 5000; ++i)
    sample.push_back(rng.uniform(0.01, x_min));
  const Result<PowerLawFit> fit = fit_power_law_tail(sample, x_min);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_EQ(fit->count, 20000);
  EXPECT_NEAR(fit->alpha, alpha, 0.05);
  EXPECT_NEAR(fit->standard_error, (alpha - 1.0) / std::sqrt(20000.0), 1e-3);
  EXPECT_LT(std::abs(fit->alpha - alpha), 4.0 * fit->standard_error);
}

TEST(PowerLawFit, LogLogSlopeOfBinnedDensityRecoversAlpha) {
  Rng rng(5);
  const double alpha = 2.45, x_min = 0.2;
  std::vector<SizeSample> samples;
  for (int i = 0; i < 50000; ++i) {
    const double x = x_min * std::pow(1.0 - rng.uniform(), -1.0 / (alpha - 1.0));
    if (x <= 1.0)
      samples.push_back({x, x * x * x});
  }
  const Result<BinnedDensity> density = log_binned_density(samples, {x_min, 1.0, 12}, 1.0);
  ASSERT_TRUE(density.ok()) << density.error().message;
  const Result<PowerLawFit> fit =
      fit_power_law_binned(density->centres, density->number_density, x_min);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  // Truncation at x = 1 bends only the normalisation, not the slope, of x^-alpha.
  EXPECT_NEAR(fit->alpha, alpha, 0.05);
  EXPECT_GT(fit->standard_error, 0.0);
}

TEST(PowerLawFit, ThresholdAboveAllDataIsAnError) {
  const std::vector<double> sample{0.1, 0.2, 0.3};
  const Result<PowerLawFit> fit = fit_power_law_tail(sample, 0.5);
  ASSERT_FALSE(fit.ok());
  EXPECT_NE(fit.error().message.find("x_min"), std::string::npos);
  EXPECT_FALSE(fit_power_law_tail(sample, 0.0).ok());
  const std::vector<double> centres{0.1, 0.2, 0.4}, density{3.0, 2.0, 1.0};
  EXPECT_FALSE(fit_power_law_binned(centres, density, 0.5).ok());
}

TEST(ExponentialFit, RecoversTheSlopeOfNoisyCoordinationData) {
  // <z> = A exp(c x) with 5 % multiplicative noise, as the paper's c = 1.55 at 78 kN.
  Rng rng(3);
  const double amplitude = 2.5, rate = 1.55;
  std::vector<double> x, z;
  for (int i = 0; i < 400; ++i) {
    x.push_back(rng.uniform(0.0, 1.0));
    z.push_back(amplitude * std::exp(rate * x.back()) * (1.0 + 0.05 * normal_deviate(rng)));
  }
  const Result<ExponentialFit> fit = fit_exponential(x, z, 0.3, 1.0);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_NEAR(fit->rate, rate, 0.02 * rate);
  EXPECT_NEAR(fit->amplitude, amplitude, 0.05 * amplitude);
  EXPECT_LT(std::abs(fit->rate - rate), 4.0 * fit->rate_standard_error);
  EXPECT_FALSE(fit_exponential(x, z, 2.0, 3.0).ok());
}

// CVFs of log-normal samples whose median scales as h^gamma: x h^-gamma collapses them.
std::vector<CollapseCurve> collapsing_curves(double gamma, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<CollapseCurve> curves;
  for (const double h : {1.0, 0.8, 0.6, 0.45, 0.3}) {
    const LogNormal law{std::log(0.15 * std::pow(h, gamma)), 0.35};
    std::vector<SizeSample> samples;
    for (double d : log_normal_sample(rng, law, 10000))
      samples.push_back({d, d * d * d});
    const Result<CumulativeVolumeFraction> cvf = cumulative_volume_fraction(samples, 1.0);
    curves.push_back({h, cvf->x, cvf->fraction});
  }
  return curves;
}

TEST(DataCollapse, RecoversTheExponentOfCurvesBuiltToCollapse) {
  for (const double gamma : {0.7, 1.3}) {
    const std::vector<CollapseCurve> curves = collapsing_curves(gamma, 17);
    const Result<CollapseFit> fit = fit_collapse_exponent(curves);
    ASSERT_TRUE(fit.ok()) << fit.error().message;
    EXPECT_NEAR(fit->gamma, gamma, 0.03);
    // The rescaled curves are far closer together than the raw ones.
    const Result<double> raw = collapse_spread(curves, 0.0);
    ASSERT_TRUE(raw.ok());
    EXPECT_LT(fit->spread, 0.05 * *raw);
  }
}

TEST(DataCollapse, NeedsTwoCurvesWithDistinctHeights) {
  std::vector<CollapseCurve> curves = collapsing_curves(0.7, 1);
  curves.resize(1);
  EXPECT_FALSE(fit_collapse_exponent(curves).ok());
  curves.push_back(curves.front());
  EXPECT_FALSE(fit_collapse_exponent(curves).ok());
  curves[1].plate_height = -1.0;
  const Result<CollapseFit> fit = fit_collapse_exponent(curves);
  ASSERT_FALSE(fit.ok());
  EXPECT_NE(fit.error().message.find("curves[1].plate_height"), std::string::npos);
}

}  // namespace
}  // namespace crush::analysis
