// Size distributions: the CVF is a cumulative fraction, the densities are normalised, and the
// population rebuilt from the fragment record conserves volume through splits and departures.
#include "crush/analysis/psd.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "crush/common/random.h"

namespace crush::analysis {
namespace {

using fracture::DeathReason;
using fracture::FragmentRecord;
using fracture::LoadState;

std::vector<SizeSample> random_samples(std::uint64_t seed, int n) {
  Rng rng(seed);
  std::vector<SizeSample> samples;
  for (int i = 0; i < n; ++i) {
    const double d = std::exp(rng.uniform(std::log(0.01), std::log(2.0)));
    samples.push_back({d, d * d * d * rng.uniform(0.3, 0.6)});
  }
  return samples;
}

TEST(CumulativeVolumeFraction, IsMonotoneAndEndsAtExactlyOne) {
  const std::vector<SizeSample> samples = random_samples(1, 3000);
  const Result<CumulativeVolumeFraction> cvf = cumulative_volume_fraction(samples);
  ASSERT_TRUE(cvf.ok()) << cvf.error().message;
  ASSERT_EQ(cvf->x.size(), samples.size());
  EXPECT_GT(cvf->fraction.front(), 0.0);
  EXPECT_EQ(cvf->fraction.back(), 1.0);
  EXPECT_EQ(cvf->x.back(), 1.0);  // d_max = the largest diameter
  for (std::size_t i = 1; i < cvf->x.size(); ++i) {
    EXPECT_GE(cvf->x[i], cvf->x[i - 1]);
    EXPECT_GE(cvf->fraction[i], cvf->fraction[i - 1]);
  }
}

TEST(CumulativeVolumeFraction, IsTheVolumeBelowEachSize) {
  // Volumes 1, 2, 3, 4 at diameters 4, 1, 3, 2 (reference 8).
  const std::vector<SizeSample> samples{{4.0, 1.0}, {1.0, 2.0}, {3.0, 3.0}, {2.0, 4.0}};
  const Result<CumulativeVolumeFraction> cvf = cumulative_volume_fraction(samples, 8.0);
  ASSERT_TRUE(cvf.ok());
  EXPECT_EQ(cvf->reference_diameter, 8.0);
  const std::vector<double> x{0.125, 0.25, 0.375, 0.5}, fraction{0.2, 0.6, 0.9, 1.0};
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_DOUBLE_EQ(cvf->x[i], x[i]);
    EXPECT_NEAR(cvf->fraction[i], fraction[i], 1e-15);
  }
}

TEST(BinnedDensity, NumberAndVolumeDensitiesIntegrateToOne) {
  const std::vector<SizeSample> samples = random_samples(2, 5000);
  const Result<BinnedDensity> density = log_binned_density(samples, {0.02, 1.0, 15});
  ASSERT_TRUE(density.ok()) << density.error().message;
  ASSERT_EQ(density->edges.size(), 16u);
  EXPECT_EQ(density->edges.front(), 0.02);
  EXPECT_EQ(density->edges.back(), 1.0);
  double number = 0.0, volume = 0.0;
  int counted = 0;
  for (std::size_t k = 0; k < 15; ++k) {
    const double width = density->edges[k + 1] - density->edges[k];
    number += density->number_density[k] * width;
    volume += density->volume_density[k] * width;
    counted += density->counts[k];
    EXPECT_NEAR(density->centres[k], std::sqrt(density->edges[k] * density->edges[k + 1]), 1e-15);
    if (k > 0) {  // geometric edges
      EXPECT_NEAR(density->edges[k + 1] / density->edges[k],
                  density->edges[k] / density->edges[k - 1], 1e-12);
    }
  }
  EXPECT_NEAR(number, 1.0, 1e-12);
  EXPECT_NEAR(volume, 1.0, 1e-12);
  EXPECT_GT(density->below, 0);
  EXPECT_EQ(density->above, 0);
  EXPECT_EQ(counted + density->below + density->above, 5000);
}

TEST(BinnedDensity, UniformInLogXHasDensityOneOverXTimesConstant) {
  // x = exp(U(ln 0.01, 0)) has p(x) = 1 / (x ln 100): x p(x) is flat.
  Rng rng(4);
  std::vector<SizeSample> samples;
  for (int i = 0; i < 200000; ++i)
    samples.push_back({std::exp(rng.uniform(std::log(0.01), 0.0)), 1.0});
  const Result<BinnedDensity> density = log_binned_density(samples, {0.01, 1.0, 10}, 1.0);
  ASSERT_TRUE(density.ok());
  for (std::size_t k = 0; k < 10; ++k) {
    // Exact bin average of 1 / (x ln 100) over [a, b] is ln(b / a) / ((b - a) ln 100).
    const double a = density->edges[k], b = density->edges[k + 1];
    EXPECT_NEAR(density->number_density[k] * (b - a) / std::log(b / a) * std::log(100.0), 1.0,
                0.03);
  }
}

TEST(BinnedDensity, BadInputIsAnErrorNamingTheArgument) {
  const std::vector<SizeSample> none;
  EXPECT_FALSE(log_binned_density(none, {}).ok());
  const std::vector<SizeSample> bad{{0.5, 1.0}, {0.0, 1.0}};
  const Result<BinnedDensity> density = log_binned_density(bad, {});
  ASSERT_FALSE(density.ok());
  EXPECT_NE(density.error().message.find("samples[1].diameter"), std::string::npos);
  const std::vector<SizeSample> good{{0.5, 1.0}, {1.0, 1.0}};
  EXPECT_FALSE(log_binned_density(good, {0.0, 1.0, 10}).ok());
  EXPECT_FALSE(log_binned_density(good, {0.1, 1.0, 0}).ok());
  EXPECT_FALSE(log_binned_density(good, {0.01, 0.1, 5}).ok());  // nothing inside the bins
  EXPECT_FALSE(cumulative_volume_fraction(none).ok());
  const std::vector<SizeSample> weightless{{0.5, 0.0}};
  EXPECT_FALSE(cumulative_volume_fraction(weightless).ok());
}

// A grain (id 1, volume 1) splits at step 10 into children 2 (0.4) and 3 (0.6); child 3 leaves
// by the generation limit at step 20 after child 2 splits into 4 (0.1) and 5 (0.3).
std::vector<FragmentRecord> hand_built_record() {
  std::vector<FragmentRecord> records(5);
  records[0] = {1, 0, 0, LoadState{0, 0.0, 0.0}, 1.0, 2.0, 0.6, 10, DeathReason::kSplit};
  records[1] = {2, 1, 1, LoadState{10, 0.5, 50.0}, 0.4, 1.5, 0.6, 20, DeathReason::kSplit};
  records[2] = {3,   1,   1,  LoadState{10, 0.5, 50.0},     0.6,
                1.7, 0.6, 20, DeathReason::kGenerationLimit};
  records[3] = {4, 2, 2, LoadState{20, 1.0, 80.0}, 0.1, 0.8, 0.6, -1, DeathReason::kAlive};
  records[4] = {5, 2, 2, LoadState{20, 1.0, 80.0}, 0.3, 1.2, 0.6, -1, DeathReason::kAlive};
  return records;
}

double total_volume(const std::vector<SizeSample>& samples) {
  double volume = 0.0;
  for (const SizeSample& s : samples)
    volume += s.volume;
  return volume;
}

TEST(Population, SplitParentsAreReplacedAndDepartedFragmentsStay) {
  const std::vector<FragmentRecord> records = hand_built_record();
  const Result<std::vector<SizeSample>> at5 = population_at_step(records, 5);
  const Result<std::vector<SizeSample>> at15 = population_at_step(records, 15);
  const Result<std::vector<SizeSample>> at25 = population_at_step(records, 25);
  ASSERT_TRUE(at5.ok() && at15.ok() && at25.ok());
  ASSERT_EQ(at5->size(), 1u);
  EXPECT_EQ((*at5)[0].diameter, 2.0);
  ASSERT_EQ(at15->size(), 2u);
  EXPECT_EQ((*at15)[0].diameter, 1.5);
  EXPECT_EQ((*at15)[1].diameter, 1.7);
  ASSERT_EQ(at25->size(), 3u);  // 3 left the simulation at 20 but is still in the sample
  EXPECT_EQ((*at25)[0].diameter, 1.7);
  EXPECT_EQ((*at25)[1].diameter, 0.8);
  EXPECT_EQ((*at25)[2].diameter, 1.2);
  for (const auto* population : {&at5, &at15, &at25})
    EXPECT_NEAR(total_volume(**population), 1.0, 1e-15);
  // At the step of a split the children have replaced the parent.
  EXPECT_EQ(population_at_step(records, 10)->size(), 2u);
  EXPECT_FALSE(population_at_step(records, -1).ok());
}

TEST(Population, SelectedByPlateDisplacementOrLoad) {
  const std::vector<FragmentRecord> records = hand_built_record();
  const std::vector<LoadState> history = birth_load_history(records);
  ASSERT_EQ(history.size(), 3u);
  EXPECT_EQ(history[1].step, 10);
  EXPECT_EQ(*last_step_at_or_below(history, LoadMeasure::kPlateDisplacement, 0.7), 10);
  EXPECT_EQ(*last_step_at_or_below(history, LoadMeasure::kPlateLoad, 100.0), 20);
  EXPECT_EQ(*last_step_at_or_below(history, LoadMeasure::kPlateLoad, 49.0), 0);
  EXPECT_FALSE(last_step_at_or_below(history, LoadMeasure::kPlateDisplacement, -0.1).ok());
  EXPECT_EQ(population_at(records, LoadMeasure::kPlateDisplacement, 0.7)->size(), 2u);
  EXPECT_EQ(population_at(records, LoadMeasure::kPlateLoad, 80.0)->size(), 3u);
  const std::vector<FragmentRecord> none;
  EXPECT_FALSE(population_at(none, LoadMeasure::kPlateLoad, 1.0).ok());
}

TEST(Population, NonPositiveDiameterInTheRecordIsAnError) {
  std::vector<FragmentRecord> records = hand_built_record();
  records[3].diameter = 0.0;
  const Result<std::vector<SizeSample>> population = population_at_step(records, 25);
  ASSERT_FALSE(population.ok());
  EXPECT_NE(population.error().message.find("records[3].diameter"), std::string::npos);
}

}  // namespace
}  // namespace crush::analysis
