// Fracture against the paper: conservation by splits, breakage at the Weibull strength, the
// size effect of the critical stress and force (the paper's first figure), and progressive
// crushing under displacement control. Units: l_c, rho_c, a_c (stress unit 612.5 Pa).
#include "crush/fracture/fracture.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include <gtest/gtest.h>

#include "support/grain_lattice.h"
#include "support/uniaxial_compression.h"
#include "support/world_settings.h"

namespace crush::fracture {
namespace {

using testing::kPaperTimeStep;

FractureSettings paper_fracture() {
  return FractureSettings{};
}  // the defaults are the paper's

double least_squares_slope(const std::vector<double>& x, const std::vector<double>& y) {
  const double n = static_cast<double>(x.size());
  const double mx = std::accumulate(x.begin(), x.end(), 0.0) / n;
  const double my = std::accumulate(y.begin(), y.end(), 0.0) / n;
  double sxy = 0.0, sxx = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
  }
  return sxy / sxx;
}

TEST(Fracture, SplitsConserveVolumeMassAndMomentumAndAddTheirCutAreas) {
  dynamics::WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  dynamics::World world(settings, dynamics::Container{});
  testing::add_lattice_of_grains(world, 1, 5.0, 4);
  for (int step = 0; step < 1500; ++step)
    ASSERT_TRUE(world.step().ok());  // lands on the plate
  FractureSettings weak = paper_fracture();
  weak.compressive_strength = weak.tensile_strength = 1e-9;  // everything loaded breaks
  Fracture fracture(weak, world);
  double cut_areas = 0.0;
  for (int pass = 0; pass < 4; ++pass) {
    ASSERT_TRUE(world.step().ok());
    // Give every piece a rigid motion to check that children inherit its velocity field.
    for (dynamics::Body& body : world.bodies()) {
      body.velocity = Vec3(0.3, -0.2, 0.1);
      body.angular_velocity = Vec3(0.5, 1.0, -2.0);
    }
    double volume = 0.0, mass = 0.0;
    Vec3 momentum = Vec3::Zero();
    for (const dynamics::Body& body : world.bodies()) {
      volume += body.shape->volume;
      mass += body.mass;
      momentum += body.mass * body.velocity;
    }
    const std::size_t events_before = fracture.events().size();
    const PassSummary summary = fracture.apply(world, {world.step_count(), 0.0, 0.0});
    ASSERT_GT(summary.splits, 0) << "pass " << pass;
    double volume_after = 0.0, mass_after = 0.0;
    Vec3 momentum_after = Vec3::Zero();
    for (const dynamics::Body& body : world.bodies()) {
      volume_after += body.shape->volume;
      mass_after += body.mass;
      momentum_after += body.mass * body.velocity;
    }
    EXPECT_NEAR(volume_after / volume, 1.0, 1e-12);
    EXPECT_NEAR(mass_after / mass, 1.0, 1e-12);
    EXPECT_LT((momentum_after - momentum).norm(), 1e-12 * momentum.norm());
    for (std::size_t e = events_before; e < fracture.events().size(); ++e) {
      cut_areas += fracture.events()[e].cut_area;
    }
    for (dynamics::Body& body : world.bodies()) {  // back at rest, so the pieces stay loaded
      body.velocity.setZero();
      body.angular_velocity.setZero();
    }
  }
  EXPECT_NEAR(fracture.fracture_area(), cut_areas, 1e-12 * cut_areas);
  // Every grain that ever existed has a record; the living ones are exactly the bodies.
  int alive = 0;
  for (const FragmentRecord& record : fracture.records())
    alive += record.death == DeathReason::kAlive;
  EXPECT_EQ(alive, static_cast<int>(world.bodies().size()));
  for (const dynamics::Body& body : world.bodies()) {
    EXPECT_EQ(fracture.record_of(body.id).death, DeathReason::kAlive);
  }
}

TEST(Fracture, FragmentsPastTheGenerationLimitOrBelowTheCutOffLeaveButStayRecorded) {
  for (const bool by_generation : {true, false}) {
    dynamics::WorldSettings settings = testing::world_settings();
    settings.time_step = kPaperTimeStep;
    dynamics::World world(settings, dynamics::Container{});
    testing::add_lattice_of_grains(world, 1, 5.0, 4);
    for (int step = 0; step < 1500; ++step)
      ASSERT_TRUE(world.step().ok());
    FractureSettings weak = paper_fracture();
    weak.compressive_strength = weak.tensile_strength = 1e-9;
    if (by_generation) {
      weak.generation_limit = 1;
    } else {
      weak.min_diameter = 1.2;  // the first children (d ~ 1.5) stay, grandchildren go
    }
    Fracture fracture(weak, world);
    for (int pass = 0; pass < 6 && !world.bodies().empty(); ++pass) {
      ASSERT_TRUE(world.step().ok());
      fracture.apply(world, {world.step_count(), 0.0, 0.0});
    }
    const DeathReason expected =
        by_generation ? DeathReason::kGenerationLimit : DeathReason::kSizeCutoff;
    int left = 0;
    double recorded_volume = 0.0;
    for (const FragmentRecord& r : fracture.records()) {
      if (r.death == expected) {
        ++left;
        EXPECT_EQ(r.death_step, r.birth.step);  // left the simulation when it was born
        if (by_generation) {
          EXPECT_EQ(r.generation, 2);
        } else {
          EXPECT_LT(r.diameter, 1.2);
        }
      }
      if (r.death != DeathReason::kSplit)
        recorded_volume += r.volume;
    }
    EXPECT_GT(left, 0);
    // The pieces in the simulation and those that left make up the original grain.
    EXPECT_NEAR(recorded_volume / fracture.records().front().volume, 1.0, 1e-12);
    for (const dynamics::Body& body : world.bodies()) {
      EXPECT_EQ(fracture.record_of(body.id).death, DeathReason::kAlive);
    }
  }
}

TEST(Fracture, DrawnFailureProbabilitiesGiveEachGrainItsOwnStrength) {
  dynamics::WorldSettings settings = testing::world_settings();
  dynamics::World world(settings, dynamics::Container{});
  testing::add_lattice_of_grains(world, 200, 20.0, 6);
  FractureSettings drawn = paper_fracture();
  drawn.draw_failure_probability = true;
  drawn.seed = 3;
  Fracture fracture(drawn, world);
  double sum = 0.0, lowest = 1.0, highest = 0.0;
  for (const FragmentRecord& r : fracture.records()) {
    sum += r.failure_probability;
    lowest = std::min(lowest, r.failure_probability);
    highest = std::max(highest, r.failure_probability);
  }
  EXPECT_NEAR(sum / 200.0, 0.5, 0.07);  // uniform on (0, 1): sd of the mean 0.02
  EXPECT_LT(lowest, 0.05);
  EXPECT_GT(highest, 0.95);
}

// On a frictionless plate every contact force is normal, F = F_n n, and the plate's side of the
// branch is the mirror image of the centroid: l = 2 (n . (x_c - x)) n, twice the normal part of
// the centroid-to-contact lever. sigma_zz doubles; its weight balances it either way.
TEST(Fracture, AWallContactsBranchVectorReachesTheMirrorImageOfTheCentroid) {
  dynamics::WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  settings.wall_friction = 0.0;
  dynamics::World world(settings, dynamics::Container{});
  testing::add_lattice_of_grains(world, 1, 5.0, 11);
  for (int step = 0; step < 1500; ++step)
    ASSERT_TRUE(world.step().ok());  // at rest on the bottom plate
  const Mat3 centre = grain_stresses(world, BranchVector::kCentreToCentre)[0];
  const Mat3 contact = grain_stresses(world, BranchVector::kCentroidToContact)[0];
  ASSERT_LT(contact(2, 2), 0.0);  // compressed by the plate
  EXPECT_NEAR(centre(2, 2) / contact(2, 2), 2.0, 1e-9);
  // Love-Weber: V sigma_zz = sum_c (z_c - z) F_cz, the plate's push times the (negative) lever
  // of the contact points below the centroid.
  const dynamics::Body& grain = world.bodies()[0];
  double moment = 0.0;
  for (const dynamics::ContactRecord& c : world.contacts())
    moment += (c.point.z() - grain.position.z()) * c.impulse.z() / settings.time_step;
  ASSERT_LT(moment, 0.0);
  EXPECT_NEAR(contact(2, 2) * grain.shape->volume / moment, 1.0, 1e-9);
}

TEST(Fracture, UniaxialCompressionBreaksAtTheWeibullStrengthOfTheGrain) {
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    const testing::FirstBreak first =
        testing::compress_until_first_break({1.0, 0.9, 0.85, 20}, seed, paper_fracture());
    ASSERT_TRUE(first.broke) << "seed " << seed;
    EXPECT_GT(first.loading_steps, 100);  // the load grew gradually up to the break
    EXPECT_NEAR(-first.sigma_zz / first.compressive_strength, 1.0, 0.02) << "seed " << seed;
  }
}

// The paper's first figure: near-spherical grains of d = 2..6 cm, 10 realizations each, against
// its lines sigma^c = 98 / d MPa and F^c = 2.0 d kN (d in cm). With the centre-to-centre branch
// vector (the default) crush measures 96.9 d^-0.997 MPa and 1.98 d^0.965 kN, geometric means
// sigma^c d = 97.3 MPa cm and F^c / d = 1.89 kN/cm (docs/validation.md). sigma^c is the Weibull
// strength, 97.2 / d MPa, but for one 6 cm realization that overshoots by 5%; F^c / d scatters by
// 12% per size with the hull's volume and height, so its mean over 50 is good to about 2%.
TEST(Fracture, CriticalStressFallsAndCriticalForceGrowsLinearlyWithSize) {
  constexpr double kStressToMPa = 612.5e-6, kForceTokN = 0.3828125e-3, kLengthToCm = 2.5;
  std::vector<double> log_d, log_sigma, log_force;
  double log_stress_prefactor = 0.0, log_force_prefactor = 0.0;  // at slopes -1 and +1
  for (const double d_cm : {2.0, 3.0, 4.0, 5.0, 6.0}) {
    const double a = 0.5 * d_cm / kLengthToCm;
    for (std::uint64_t seed = 1; seed <= 10; ++seed) {
      const testing::FirstBreak first =
          testing::compress_until_first_break({a, a, a, 20}, 100 * seed + 7, paper_fracture());
      ASSERT_TRUE(first.broke) << "d " << d_cm << " seed " << seed;
      const double d = first.diameter * kLengthToCm;
      const double sigma = -first.sigma_zz * kStressToMPa;
      const double force = first.plate_force * kForceTokN;
      log_d.push_back(std::log(d));
      log_sigma.push_back(std::log(sigma));
      log_force.push_back(std::log(force));
      log_stress_prefactor += std::log(sigma * d) / 50.0;
      log_force_prefactor += std::log(force / d) / 50.0;
    }
  }
  EXPECT_NEAR(least_squares_slope(log_d, log_sigma), -1.0, 0.1);
  EXPECT_NEAR(least_squares_slope(log_d, log_force), 1.0, 0.15);
  EXPECT_NEAR(std::exp(log_stress_prefactor) / 98.0, 1.0, 0.05);  // paper: 98 MPa cm
  EXPECT_NEAR(std::exp(log_force_prefactor) / 2.0, 1.0, 0.1);     // paper: 2.0 kN / cm
}

TEST(Fracture, DisplacementControlKeepsBreakingTheGrainAsThePlateDescends) {
  dynamics::WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  settings.grain_friction = 0.3;
  settings.wall_friction = 0.0;
  dynamics::World world(settings, dynamics::Container{});
  testing::add_lattice_of_grains(world, 1, 5.0, 8);
  for (int step = 0; step < 1500; ++step)
    ASSERT_TRUE(world.step().ok());
  dynamics::TopPlate plate;
  plate.mode = dynamics::TopPlateMode::kKinematic;
  plate.velocity = -0.05;  // 100 x the paper's 2.5e-4 m/s, still slow against the grain's dynamics
  plate.height = testing::highest_vertex(world) + 1e-3;
  const double start_height = plate.height;
  ASSERT_TRUE(world.place_top_plate(plate).ok());
  Fracture fracture(paper_fracture(), world);
  std::vector<int> fragments_at_quarter;
  const int steps = 20000;  // the plate descends by 1 l_c, half the grain
  for (int step = 0; step < steps; ++step) {
    Result<dynamics::StepReport> report = world.step();
    ASSERT_TRUE(report.ok()) << report.error().message;
    fracture.apply(world, {report->step, start_height - world.top_plate_height(),
                           -report->wall_force[dynamics::kTopPlate].z()});
    if ((step + 1) % (steps / 4) == 0)
      fragments_at_quarter.push_back(static_cast<int>(world.bodies().size()));
  }
  ASSERT_EQ(fragments_at_quarter.size(), 4u);
  for (std::size_t k = 1; k < 4; ++k)
    EXPECT_GT(fragments_at_quarter[k], fragments_at_quarter[k - 1]);
  EXPECT_GT(fracture.fracture_area(), 0.0);
  // The fragments still fit between the plates.
  EXPECT_LE(testing::highest_vertex(world), world.top_plate_height() + 2e-3);
}

}  // namespace
}  // namespace crush::fracture
