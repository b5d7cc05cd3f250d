// The one PSD recipe: what it averages, what it counts, and when it calls a fit meaningful.
#include "crush/analysis/psd_recipe.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "crush/analysis/averages.h"
#include "crush/analysis/fits.h"
#include "crush/common/random.h"

namespace crush::analysis {
namespace {

// Fragments with log-uniform diameters in [d_low, d_high] and volumes ~ d^3.
std::vector<SizeSample> fragments(std::uint64_t seed, int n, double d_low, double d_high) {
  Rng rng(seed);
  std::vector<SizeSample> sample;
  for (int i = 0; i < n; ++i) {
    const double d = std::exp(rng.uniform(std::log(d_low), std::log(d_high)));
    sample.push_back({d, 0.4 * d * d * d});
  }
  return sample;
}

int count_at_or_above(const std::vector<std::vector<SizeSample>>& realizations, double x_min) {
  int count = 0;
  for (const auto& sample : realizations) {
    double d_max = 0.0;
    for (const SizeSample& s : sample)
      d_max = std::max(d_max, s.diameter);
    for (const SizeSample& s : sample)
      count += s.diameter / d_max >= x_min;
  }
  return count;
}

TEST(PsdRecipe, OneRealizationIsItsOwnResampledCvfWithNoSpread) {
  const std::vector<std::vector<SizeSample>> one{fragments(1, 400, 1e-3, 0.05)};
  Result<PsdMeasurement> m = measure_psd(one);
  ASSERT_TRUE(m.ok()) << m.error().message;
  Result<CumulativeVolumeFraction> cvf = cumulative_volume_fraction(one[0]);
  ASSERT_TRUE(cvf.ok());
  Result<std::vector<double>> resampled = resample_cvf(cvf->x, cvf->fraction, m->x);
  ASSERT_TRUE(resampled.ok());
  ASSERT_EQ(m->cvf_mean.size(), resampled->size());
  for (std::size_t i = 0; i < m->x.size(); ++i) {
    EXPECT_EQ(m->cvf_mean[i], (*resampled)[i]);
    EXPECT_EQ(m->cvf_sd[i], 0.0);
  }
  EXPECT_EQ(m->x.front(), PsdRecipe{}.x_min);
  EXPECT_EQ(m->x.back(), 1.0);
  EXPECT_EQ(m->cvf_mean.back(), 1.0);
}

TEST(PsdRecipe, TheLogNormalFitOfOneRealizationIsTheFitToItsRawCvfWhateverTheGrid) {
  // Sizes within 30 % of each other: a grid of 7 % steps would see them as a few points.
  const std::vector<std::vector<SizeSample>> one{fragments(7, 40, 0.035, 0.05)};
  Result<CumulativeVolumeFraction> cvf = cumulative_volume_fraction(one[0]);
  ASSERT_TRUE(cvf.ok());
  Result<LogNormalCdfFit> raw = fit_log_normal_cdf(cvf->x, cvf->fraction);
  ASSERT_TRUE(raw.ok()) << raw.error().message;
  for (int grid_points : {20, 100, 1000}) {
    PsdRecipe recipe;
    recipe.grid_points = grid_points;
    Result<PsdMeasurement> m = measure_psd(one, recipe);
    ASSERT_TRUE(m.ok()) << m.error().message;
    ASSERT_TRUE(m->log_normal.has_value());
    EXPECT_NEAR(m->log_normal->parameters.mu, raw->parameters.mu, 1e-9) << grid_points;
    EXPECT_NEAR(m->log_normal->parameters.sigma, raw->parameters.sigma, 1e-9) << grid_points;
  }
}

TEST(PsdRecipe, CountsTheFragmentsInEachFitRangeOverAllRealizations) {
  const std::vector<std::vector<SizeSample>> three{
      fragments(2, 300, 1e-4, 0.05), fragments(3, 200, 1e-3, 0.04), fragments(4, 100, 1e-2, 0.05)};
  const PsdRecipe recipe;
  Result<PsdMeasurement> m = measure_psd(three, recipe);
  ASSERT_TRUE(m.ok()) << m.error().message;
  EXPECT_EQ(m->realizations, 3);
  EXPECT_EQ(m->fragments, 600);
  EXPECT_EQ(m->log_normal_fragments, count_at_or_above(three, recipe.x_min));
  EXPECT_EQ(m->power_law_fragments, count_at_or_above(three, recipe.tail_x_min));
  ASSERT_TRUE(m->power_law.has_value());
  EXPECT_EQ(m->power_law->count, m->power_law_fragments);
  EXPECT_GE(m->power_law_fragments, recipe.min_power_law_fragments);
  EXPECT_TRUE(m->power_law_meaningful);
  EXPECT_TRUE(m->log_normal_meaningful);
  EXPECT_TRUE(fit_warnings(*m, recipe).empty());
  // The spread is the sample standard deviation of three different curves: somewhere > 0.
  double largest_sd = 0.0;
  for (double sd : m->cvf_sd)
    largest_sd = std::max(largest_sd, sd);
  EXPECT_GT(largest_sd, 0.0);
}

TEST(PsdRecipe, AFitFromThreeFragmentsIsReportedButNotMeaningful) {
  // Three unbroken grains: the "alpha 1.62 +- 0.36" came from data like this.
  const std::vector<std::vector<SizeSample>> grains{
      {{0.050, 2.6e-5}, {0.047, 2.2e-5}, {0.044, 1.8e-5}}};
  Result<PsdMeasurement> m = measure_psd(grains);
  ASSERT_TRUE(m.ok()) << m.error().message;
  EXPECT_EQ(m->fragments, 3);
  EXPECT_EQ(m->power_law_fragments, 3);
  EXPECT_EQ(m->log_normal_fragments, 3);
  EXPECT_TRUE(m->power_law.has_value());  // a number exists ...
  EXPECT_FALSE(m->power_law_meaningful);  // ... and is flagged
  EXPECT_FALSE(m->log_normal_meaningful);
  const std::vector<std::string> warnings = fit_warnings(*m);
  ASSERT_EQ(warnings.size(), 2u);
  EXPECT_NE(warnings[0].find("3 fragments"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[0].find("10"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[1].find("3 fragments"), std::string::npos) << warnings[1];
  EXPECT_NE(warnings[1].find("50"), std::string::npos) << warnings[1];
}

TEST(PsdRecipe, TheMinimumIsInclusiveAndASettingOfTheRecipe) {
  std::vector<std::vector<SizeSample>> tail{fragments(5, 50, 0.2 * 0.05 * 1.0001, 0.05)};
  tail[0].push_back({0.05, 0.4 * 0.05 * 0.05 * 0.05});  // d_max exactly, x = 1
  PsdRecipe recipe;
  recipe.min_power_law_fragments = 51;
  Result<PsdMeasurement> m = measure_psd(tail, recipe);
  ASSERT_TRUE(m.ok()) << m.error().message;
  EXPECT_EQ(m->power_law_fragments, 51);
  EXPECT_TRUE(m->power_law_meaningful);
  recipe.min_power_law_fragments = 52;
  EXPECT_FALSE(measure_psd(tail, recipe)->power_law_meaningful);
}

TEST(PsdRecipe, BadInputIsAnErrorNamingIt) {
  EXPECT_FALSE(measure_psd({}).ok());
  const std::vector<std::vector<SizeSample>> empty_one{{}};
  EXPECT_FALSE(measure_psd(empty_one).ok());
  const std::vector<std::vector<SizeSample>> one{fragments(6, 10, 1e-3, 1e-2)};
  PsdRecipe recipe;
  recipe.x_min = 1.5;
  Result<PsdMeasurement> bad = measure_psd(one, recipe);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("x_min"), std::string::npos) << bad.error().message;
}

}  // namespace
}  // namespace crush::analysis
