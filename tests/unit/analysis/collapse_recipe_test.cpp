// The data-collapse recipe: realizations whose fragment sizes shrink as h^gamma give back gamma,
// pooled and per realization, however their snapshots' heights scatter.
#include "crush/analysis/collapse_recipe.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "crush/common/random.h"
#include "support/log_normal_sample.h"

namespace crush::analysis {
namespace {

constexpr double kHeights[] = {0.03, 0.025, 0.02, 0.015, 0.01};

// Snapshots of `realizations` runs at the targets kHeights: each realization's plate is a little
// off the target (as a step overshoots it), and its sizes are log-normal with a median of
// 0.3 h^gamma, so d h^-gamma has the same distribution at every height.
std::vector<std::vector<CollapseSnapshot>> shrinking_realizations(double gamma, int realizations,
                                                                  std::uint64_t seed) {
  Rng rng(seed);
  std::vector<std::vector<CollapseSnapshot>> targets;
  for (const double target : kHeights) {
    std::vector<CollapseSnapshot>& snapshots = targets.emplace_back();
    for (int k = 0; k < realizations; ++k) {
      CollapseSnapshot s;
      s.realization = k;
      s.plate_height = target * (1.0 - 0.02 * rng.uniform());
      const LogNormal law{std::log(0.3 * std::pow(s.plate_height, gamma)), 0.4};
      for (double d : test::log_normal_sample(rng, law, 3000))
        s.sizes.push_back({d, d * d * d});
      snapshots.push_back(std::move(s));
    }
  }
  return targets;
}

TEST(CollapseRecipe, RecoversGammaPooledAndInEveryRealization) {
  for (const double gamma : {0.7, 1.2}) {
    const auto targets = shrinking_realizations(gamma, 4, 31);
    const Result<CollapseMeasurement> m = measure_collapse(targets, 4);
    ASSERT_TRUE(m.ok()) << m.error().message;
    EXPECT_NEAR(m->pooled.gamma, gamma, 0.03);
    ASSERT_EQ(m->gammas.size(), 4u);
    EXPECT_EQ(m->realizations_fitted, 4);
    for (const std::optional<double>& g : m->gammas) {
      ASSERT_TRUE(g.has_value());
      EXPECT_NEAR(*g, gamma, 0.05);
    }
    EXPECT_NEAR(m->gamma_mean, gamma, 0.03);
    EXPECT_GT(m->gamma_sd, 0.0);
    EXPECT_LT(m->gamma_sd, 0.05);
    ASSERT_EQ(m->mean_plate_heights.size(), 5u);
    for (std::size_t t = 0; t < 5; ++t) {
      EXPECT_LT(m->mean_plate_heights[t], kHeights[t]);
      EXPECT_GT(m->mean_plate_heights[t], 0.98 * kHeights[t]);
      EXPECT_EQ(m->snapshots_per_target[t], 4);
    }
  }
}

// Sizes that do not shrink with h collapse at gamma = 0: the recipe sees the sizes themselves,
// not each curve normalised by its own largest fragment.
TEST(CollapseRecipe, SizesThatDoNotShrinkGiveGammaZeroAndShrinkingOnesDoNot) {
  const Result<CollapseMeasurement> still = measure_collapse(shrinking_realizations(0.0, 3, 5), 3);
  ASSERT_TRUE(still.ok()) << still.error().message;
  EXPECT_NEAR(still->pooled.gamma, 0.0, 0.03);
  const Result<CollapseMeasurement> shrinking =
      measure_collapse(shrinking_realizations(0.7, 3, 5), 3);
  ASSERT_TRUE(shrinking.ok());
  EXPECT_GT(shrinking->pooled.gamma, 0.6);
}

TEST(CollapseRecipe, ARealizationWithOneHeightHasNoGammaOfItsOwnButCountsInThePool) {
  auto targets = shrinking_realizations(0.7, 3, 9);
  for (std::size_t t = 1; t < targets.size(); ++t)
    targets[t].pop_back();  // realization 2 has only the first height
  const Result<CollapseMeasurement> m = measure_collapse(targets, 3);
  ASSERT_TRUE(m.ok()) << m.error().message;
  EXPECT_FALSE(m->gammas[2].has_value());
  EXPECT_EQ(m->realizations_fitted, 2);
  EXPECT_EQ(m->snapshots_per_target[0], 3);
  EXPECT_EQ(m->snapshots_per_target[1], 2);
  EXPECT_NEAR(m->pooled.gamma, 0.7, 0.05);
}

TEST(CollapseRecipe, RefusesTooFewTargetsAndBadSnapshotsNamingWhat) {
  auto targets = shrinking_realizations(0.7, 2, 3);
  std::vector<std::vector<CollapseSnapshot>> one(targets.begin(), targets.begin() + 1);
  EXPECT_FALSE(measure_collapse(one, 2).ok());

  auto outside = targets;
  outside[0][1].realization = 2;
  Result<CollapseMeasurement> m = measure_collapse(outside, 2);
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.error().message.find("realization"), std::string::npos);

  auto empty = targets;
  empty[1][0].sizes.clear();
  m = measure_collapse(empty, 2);
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.error().message.find("sizes"), std::string::npos);

  auto flat = targets;
  flat[2][0].plate_height = 0.0;
  m = measure_collapse(flat, 2);
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.error().message.find("plate_height"), std::string::npos);
}

}  // namespace
}  // namespace crush::analysis
