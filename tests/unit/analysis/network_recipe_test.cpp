// The one network recipe: contact points become pairs as pair_forces makes them, and the
// aggregate over realizations is the mean of each realization's curve.
#include "crush/analysis/network_recipe.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace crush::analysis {
namespace {

// Three grains in a row along z, the middle one touching both, and a fourth touching none.
NetworkSample column(double force) {
  NetworkSample sample;
  sample.pairs = pairs_of_points(
      std::vector<PointForce>{{0, 1, Vec3::UnitZ(), force}, {1, 2, Vec3::UnitZ(), 2.0 * force}});
  sample.diameters = {0.05, 0.04, 0.03, 0.02};
  sample.generations = {0, 1, 4, 5};
  return sample;
}

TEST(NetworkRecipe, PointsOfOnePairAddUpInEitherOrderAndForcelessPairsAreDropped) {
  const std::vector<PointForce> points{{2, 1, Vec3(0, 0, -1), 3.0},  // from 2 to 1: flipped
                                       {1, 2, Vec3(1, 0, 0), 1.0},
                                       {0, 3, Vec3::UnitZ(), 0.0}};
  const std::vector<PairForce> pairs = pairs_of_points(points);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].grain_a, 1);
  EXPECT_EQ(pairs[0].grain_b, 2);
  EXPECT_EQ(pairs[0].point_count, 2);
  EXPECT_DOUBLE_EQ(pairs[0].normal_force, 4.0);
  EXPECT_NEAR(pairs[0].normal.norm(), 1.0, 1e-15);
  EXPECT_NEAR(pairs[0].normal.dot(Vec3(1, 0, 1).normalized()), 1.0, 1e-15);
}

TEST(NetworkRecipe, IdenticalRealizationsAverageToOneOfThemWithNoSpread) {
  const std::vector<NetworkSample> one{column(10.0)};
  const std::vector<NetworkSample> three{column(10.0), column(10.0), column(10.0)};
  Result<NetworkMeasurement> single = measure_network(one);
  Result<NetworkMeasurement> pooled = measure_network(three);
  ASSERT_TRUE(single.ok()) << single.error().message;
  ASSERT_TRUE(pooled.ok()) << pooled.error().message;
  EXPECT_EQ(pooled->realizations, 3);
  EXPECT_EQ(pooled->contacts, 3 * single->contacts);
  ASSERT_EQ(pooled->fn_star_all.size(), single->fn_star_all.size());
  for (std::size_t b = 0; b < single->fn_star_all.size(); ++b) {
    EXPECT_DOUBLE_EQ(pooled->fn_star_all[b], single->fn_star_all[b]);
    EXPECT_EQ(pooled->fn_star_all_sd[b], 0.0);
  }
  // Grains are pooled: every bin has three times the grains and the same mean.
  for (std::size_t b = 0; b < single->coordination.size(); ++b) {
    EXPECT_EQ(pooled->coordination[b].count, 3 * single->coordination[b].count);
    EXPECT_DOUBLE_EQ(pooled->coordination[b].mean, single->coordination[b].mean);
  }
}

TEST(NetworkRecipe, TheAnisotropyAndCoordinationAreThoseOfTheContactStatistics) {
  const NetworkSample sample = column(10.0);
  const std::vector<NetworkSample> one{sample};
  Result<NetworkMeasurement> m = measure_network(one);
  ASSERT_TRUE(m.ok()) << m.error().message;
  Result<std::vector<AngularBin>> direct = normal_force_by_zenith(sample.pairs, 18);
  ASSERT_TRUE(direct.ok());
  ASSERT_EQ(m->phi_centre.size(), direct->size());
  for (std::size_t b = 0; b < direct->size(); ++b) {
    EXPECT_DOUBLE_EQ(m->phi_centre[b], (*direct)[b].phi_centre);
    EXPECT_DOUBLE_EQ(m->fn_star_all[b], (*direct)[b].normalised);
  }
  // Generation < 4: only the pair (0, 1); its force is half the largest, but normalised alone.
  EXPECT_EQ(m->young_contacts, 1);
  double largest_young = 0.0;
  for (double v : m->fn_star_young)
    largest_young = std::max(largest_young, v);
  EXPECT_DOUBLE_EQ(largest_young, 1.0);
  // z: 1, 2, 1, 0 for the four grains; their mean over all bins is 1.
  int grains = 0;
  double z_sum = 0.0;
  for (const SizeBin& bin : m->coordination) {
    grains += bin.count;
    z_sum += bin.mean * bin.count;
  }
  EXPECT_EQ(grains, 4);
  EXPECT_DOUBLE_EQ(z_sum, 4.0);
}

TEST(NetworkRecipe, ARealizationWithoutContactsCountsAsZeroNotAsAnError) {
  NetworkSample lone;
  lone.diameters = {0.05};
  lone.generations = {0};
  const std::vector<NetworkSample> both{column(10.0), lone};
  Result<NetworkMeasurement> m = measure_network(both);
  ASSERT_TRUE(m.ok()) << m.error().message;
  Result<NetworkMeasurement> with_contacts =
      measure_network(std::vector<NetworkSample>{column(10.0)});
  for (std::size_t b = 0; b < m->fn_star_all.size(); ++b)
    EXPECT_DOUBLE_EQ(m->fn_star_all[b], 0.5 * with_contacts->fn_star_all[b]);
  EXPECT_FALSE(measure_network({}).ok());
}

}  // namespace
}  // namespace crush::analysis
