// Averages over realizations and the resampling of a CVF onto a common grid.
#include "crush/analysis/averages.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace crush::analysis {
namespace {

TEST(Averages, ScalarMeanAndSampleDeviation) {
  const std::vector<double> values{2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0};
  const Result<ScalarStatistics> statistics = scalar_statistics(values);
  ASSERT_TRUE(statistics.ok());
  EXPECT_DOUBLE_EQ(statistics->mean, 5.0);
  EXPECT_NEAR(statistics->standard_deviation, std::sqrt(32.0 / 7.0), 1e-14);
  const std::vector<double> single{3.0};
  EXPECT_EQ(scalar_statistics(single)->standard_deviation, 0.0);
  EXPECT_FALSE(scalar_statistics(std::vector<double>{}).ok());
}

TEST(Averages, PointwiseOverCurvesOnACommonGrid) {
  const std::vector<std::vector<double>> curves{{0.0, 1.0, 2.0}, {2.0, 1.0, 4.0}};
  const Result<PointwiseStatistics> statistics = pointwise_statistics(curves);
  ASSERT_TRUE(statistics.ok());
  EXPECT_EQ(statistics->realizations, 2);
  EXPECT_EQ(statistics->mean, (std::vector<double>{1.0, 1.0, 3.0}));
  EXPECT_NEAR(statistics->standard_deviation[0], std::sqrt(2.0), 1e-15);
  EXPECT_EQ(statistics->standard_deviation[1], 0.0);
  const std::vector<std::vector<double>> ragged{{0.0, 1.0}, {1.0}};
  const Result<PointwiseStatistics> error = pointwise_statistics(ragged);
  ASSERT_FALSE(error.ok());
  EXPECT_NE(error.error().message.find("curves[1]"), std::string::npos);
}

TEST(Averages, ResamplingIsExactForACvfLinearInLogX) {
  // F = ln(x / 0.01) / ln(100) on [0.01, 1], sampled at a few irregular points.
  auto law = [](double x) { return std::log(x / 0.01) / std::log(100.0); };
  const std::vector<double> x{0.01, 0.013, 0.05, 0.2, 0.21, 0.7, 1.0};
  std::vector<double> cvf;
  for (double v : x)
    cvf.push_back(law(v));
  const Result<std::vector<double>> grid = geometric_grid(0.01, 1.0, 25);
  ASSERT_TRUE(grid.ok());
  EXPECT_EQ(grid->front(), 0.01);
  EXPECT_EQ(grid->back(), 1.0);
  const Result<std::vector<double>> resampled = resample_cvf(x, cvf, *grid);
  ASSERT_TRUE(resampled.ok()) << resampled.error().message;
  for (std::size_t k = 0; k < grid->size(); ++k)
    EXPECT_NEAR((*resampled)[k], law((*grid)[k]), 1e-12);
  // Outside the sample: no volume below the smallest fragment, all of it above the largest.
  const std::vector<double> outside{0.001, 2.0};
  const Result<std::vector<double>> tails = resample_cvf(x, cvf, outside);
  EXPECT_EQ((*tails)[0], 0.0);
  EXPECT_EQ((*tails)[1], 1.0);
}

TEST(Averages, ResamplingTakesTheTopOfAStepAtTiedSizes) {
  const std::vector<double> x{0.1, 0.5, 0.5, 1.0}, cvf{0.1, 0.3, 0.6, 1.0};
  const std::vector<double> at{0.5};
  EXPECT_EQ((*resample_cvf(x, cvf, at))[0], 0.6);
  const std::vector<double> unsorted{0.5, 0.1, 0.7, 1.0};
  EXPECT_FALSE(resample_cvf(unsorted, cvf, at).ok());
  EXPECT_FALSE(geometric_grid(0.0, 1.0, 10).ok());
  EXPECT_FALSE(geometric_grid(0.1, 1.0, 1).ok());
}

}  // namespace
}  // namespace crush::analysis
