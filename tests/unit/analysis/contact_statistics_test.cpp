// Contact statistics on hand-built and synthetic contact lists: per-pair forces, the anisotropy
// <f_n>*(phi) of a known angular law, coordination counts, force-network edges.
#include "crush/analysis/contact_statistics.h"

#include <cmath>
#include <memory>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "crush/common/random.h"
#include "support/world_settings.h"

namespace crush::analysis {
namespace {

using dynamics::ContactRecord;

constexpr double kTimeStep = 1e-3;

// A contact point whose normal force is `force` (impulse = force h along the normal).
ContactRecord contact(int a, int b, const Vec3& normal, double force) {
  ContactRecord record;
  record.body_a = a;
  record.body_b = b;
  record.normal = normal.normalized();
  record.impulse = force * kTimeStep * record.normal;
  return record;
}

TEST(PairForces, SumThePointsOfAPairAndDropWallsAndOpenContacts) {
  const Vec3 z = Vec3::UnitZ();
  const std::vector<ContactRecord> contacts{
      contact(0, 1, z, 2.0),
      contact(0, 1, z, 3.0),
      contact(1, 0, -z, 1.0),                            // the same pair seen from the other grain
      contact(2, 1, Vec3::UnitX(), 0.0),                 // anticipated, no force
      contact(-1 - dynamics::kBottomPlate, 2, z, 50.0),  // wall
  };
  const Result<std::vector<PairForce>> pairs = pair_forces(contacts, kTimeStep);
  ASSERT_TRUE(pairs.ok()) << pairs.error().message;
  ASSERT_EQ(pairs->size(), 1u);
  EXPECT_EQ((*pairs)[0].grain_a, 0);
  EXPECT_EQ((*pairs)[0].grain_b, 1);
  EXPECT_EQ((*pairs)[0].point_count, 3);
  EXPECT_NEAR((*pairs)[0].normal_force, 6.0, 1e-12);
  EXPECT_NEAR(((*pairs)[0].normal - z).norm(), 0.0, 1e-15);
  EXPECT_FALSE(pair_forces(contacts, 0.0).ok());
}

TEST(ForceAnisotropy, ReproducesAKnownAngularLawWithMaximumOne) {
  // f_n = 1 + cos^2 phi at the bin centres, random azimuth and random choice of grain A.
  Rng rng(12);
  const int bins = 18;
  std::vector<ContactRecord> contacts;
  for (int k = 0; k < bins; ++k) {
    const double phi = (k + 0.5) * std::numbers::pi / bins;
    for (int c = 0; c < 40; ++c) {
      const double theta = rng.uniform(0.0, 2.0 * std::numbers::pi);
      const Vec3 n(std::sin(phi) * std::cos(theta), std::sin(phi) * std::sin(theta), std::cos(phi));
      const int a = static_cast<int>(contacts.size());
      const double f = 1.0 + std::cos(phi) * std::cos(phi);
      contacts.push_back(rng.uniform() < 0.5 ? contact(a, a + 100000, n, f)
                                             : contact(a + 100000, a, -n, f));
    }
  }
  // A strong horizontal wall contact does not enter.
  contacts.push_back(contact(-1 - dynamics::kSideWall, 0, Vec3::UnitX(), 1e6));
  const Result<std::vector<PairForce>> pairs = pair_forces(contacts, kTimeStep);
  ASSERT_TRUE(pairs.ok());
  const Result<std::vector<AngularBin>> anisotropy = normal_force_by_zenith(*pairs, bins);
  ASSERT_TRUE(anisotropy.ok()) << anisotropy.error().message;
  ASSERT_EQ(anisotropy->size(), static_cast<std::size_t>(bins));
  const double largest = 1.0 + std::pow(std::cos(std::numbers::pi / (2 * bins)), 2);
  double maximum = 0.0;
  for (const AngularBin& bin : *anisotropy) {
    const double phi = bin.phi_centre * std::numbers::pi / 180.0;
    EXPECT_NEAR(bin.mean_normal_force, 1.0 + std::cos(phi) * std::cos(phi), 1e-9);
    EXPECT_NEAR(bin.normalised, (1.0 + std::cos(phi) * std::cos(phi)) / largest, 1e-9);
    EXPECT_EQ(bin.count, 80);  // each pair at phi and at 180 - phi
    maximum = std::max(maximum, bin.normalised);
  }
  EXPECT_EQ(maximum, 1.0);
  EXPECT_NEAR((*anisotropy)[0].phi_lo, 0.0, 0.0);
  EXPECT_NEAR(anisotropy->back().phi_hi, 180.0, 0.0);
}

TEST(ForceAnisotropy, GenerationFilterKeepsPairsOfYoungGrainsOnly) {
  // N2: grains 0, 1 young (vertical strong contact), grain 2 old (horizontal contacts).
  const std::vector<ContactRecord> contacts{contact(0, 1, Vec3::UnitZ(), 10.0),
                                            contact(0, 2, Vec3::UnitX(), 30.0),
                                            contact(1, 2, Vec3::UnitY(), 30.0)};
  const Result<std::vector<PairForce>> all = pair_forces(contacts, kTimeStep);
  ASSERT_TRUE(all.ok());
  const std::vector<int> generation{0, 3, 4};
  const Result<std::vector<PairForce>> young = pairs_below_generation(*all, generation, 4);
  ASSERT_TRUE(young.ok());
  ASSERT_EQ(young->size(), 1u);
  const Result<std::vector<AngularBin>> n1 = normal_force_by_zenith(*all, 2);
  const Result<std::vector<AngularBin>> n2 = normal_force_by_zenith(*young, 4);
  ASSERT_TRUE(n1.ok() && n2.ok());
  // N1 with bins [0, 90), [90, 180]: horizontal pairs fall in the second bin.
  EXPECT_EQ((*n1)[1].normalised, 1.0);
  EXPECT_NEAR((*n1)[0].mean_normal_force, (10.0 + 30.0 + 30.0) / 3.0, 1e-12);
  EXPECT_EQ((*n2)[0].normalised, 1.0);
  EXPECT_EQ((*n2)[3].normalised, 1.0);
  EXPECT_EQ((*n2)[1].count, 0);
  const std::vector<int> short_generation{0};
  EXPECT_FALSE(pairs_below_generation(*all, short_generation, 4).ok());
  const std::vector<PairForce> none;
  EXPECT_FALSE(normal_force_by_zenith(none, 18).ok());
}

TEST(Coordination, CountsDistinctGrainPartnersWithPositiveForce) {
  const Vec3 z = Vec3::UnitZ();
  const std::vector<ContactRecord> contacts{
      contact(0, 1, z, 1.0),
      contact(0, 1, z, 2.0),                            // one pair, two points
      contact(2, 0, z, 1.0),                            // 0-2
      contact(1, 2, z, 0.0),                            // no force: not a contact
      contact(-1 - dynamics::kBottomPlate, 3, z, 5.0),  // wall: not counted
      contact(-1 - dynamics::kTopPlate, 0, -z, 5.0),
  };
  const Result<std::vector<PairForce>> pairs = pair_forces(contacts, kTimeStep);
  ASSERT_TRUE(pairs.ok());
  const Result<std::vector<int>> z_count = coordination_numbers(*pairs, 4);
  ASSERT_TRUE(z_count.ok()) << z_count.error().message;
  EXPECT_EQ(*z_count, (std::vector<int>{2, 1, 1, 0}));
  EXPECT_FALSE(coordination_numbers(*pairs, 2).ok());  // pair (0, 2) needs 3 grains
}

TEST(Coordination, MeanBySizeAndExponentialFitRecoverTheLaw) {
  // z = round(2 exp(1.8 x)) would be too coarse; use the exact law as values per grain.
  Rng rng(8);
  std::vector<double> diameters, z;
  for (int i = 0; i < 4000; ++i) {
    diameters.push_back(rng.uniform(0.01, 3.0));
    z.push_back(2.0 * std::exp(1.8 * diameters.back() / 3.0));
  }
  diameters.push_back(3.0);
  z.push_back(2.0 * std::exp(1.8));
  const Result<std::vector<SizeBin>> bins = mean_by_size(z, diameters, 20);
  ASSERT_TRUE(bins.ok()) << bins.error().message;
  int total = 0;
  for (const SizeBin& bin : *bins)
    total += bin.count;
  EXPECT_EQ(total, 4001);
  const Result<ExponentialFit> fit = fit_size_bins_exponential(*bins, 0.3, 1.0);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  // Bin means of exp(c x) are exp(c x_centre) sinh(c w/2) / (c w/2): the slope is unbiased.
  EXPECT_NEAR(fit->rate, 1.8, 0.02 * 1.8);
  const std::vector<int> counts{1, 2, 3};
  const std::vector<double> two{1.0, 2.0};
  EXPECT_FALSE(coordination_by_size(counts, two, 10).ok());
  const std::vector<double> bad{1.0, -2.0, 3.0};
  const Result<std::vector<SizeBin>> error = coordination_by_size(counts, bad, 10);
  ASSERT_FALSE(error.ok());
  EXPECT_NE(error.error().message.find("diameters[1]"), std::string::npos);
}

TEST(ForceNetwork, OneEdgePerPairBetweenTheGrainCentres) {
  const std::vector<ContactRecord> contacts{contact(0, 1, Vec3::UnitZ(), 1.5),
                                            contact(0, 1, Vec3::UnitZ(), 2.5),
                                            contact(1, 2, Vec3::UnitX(), 0.0)};
  const Result<std::vector<PairForce>> pairs = pair_forces(contacts, kTimeStep);
  ASSERT_TRUE(pairs.ok());
  const std::vector<Vec3> positions{Vec3(0, 0, 0), Vec3(0, 0, 1), Vec3(1, 0, 1)};
  const Result<std::vector<ForceEdge>> edges = force_network(*pairs, positions);
  ASSERT_TRUE(edges.ok());
  ASSERT_EQ(edges->size(), 1u);
  EXPECT_EQ((*edges)[0].position_b, positions[1]);
  EXPECT_NEAR((*edges)[0].normal_force, 4.0, 1e-12);
  const std::vector<Vec3> one{Vec3::Zero()};
  EXPECT_FALSE(force_network(*pairs, one).ok());
}

TEST(WorldAdapters, ReadDiametersPositionsAndGenerationsByBodyIndex) {
  dynamics::World world(testing::world_settings(), dynamics::Container{});
  for (const double d : {1.0, 0.5}) {
    auto shape = std::make_shared<dynamics::GrainShape>(
        dynamics::GrainShape{*geometry::ConvexPolyhedron::box(d, d, d)});
    shape->diameter = d;
    dynamics::Body body;
    body.shape = shape;
    body.mass = 1.0;
    body.position = Vec3(d, 0.0, 0.0);
    world.add_body(body);
  }
  EXPECT_EQ(grain_diameters(world), (std::vector<double>{1.0, 0.5}));
  EXPECT_EQ(grain_positions(world)[1], Vec3(0.5, 0.0, 0.0));
  std::vector<fracture::FragmentRecord> records(2);
  records[0].id = world.bodies()[1].id;
  records[0].generation = 3;
  records[1].id = world.bodies()[0].id;
  records[1].generation = 1;
  const Result<std::vector<int>> generations = grain_generations(world, records);
  ASSERT_TRUE(generations.ok());
  EXPECT_EQ(*generations, (std::vector<int>{1, 3}));
  records.pop_back();
  EXPECT_FALSE(grain_generations(world, records).ok());
  const Result<std::vector<PairForce>> no_contacts = pair_forces(world);  // before any step
  ASSERT_TRUE(no_contacts.ok());
  EXPECT_TRUE(no_contacts->empty());
}

}  // namespace
}  // namespace crush::analysis
