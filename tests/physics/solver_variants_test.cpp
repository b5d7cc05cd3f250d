// The contact-dynamics invariants again, for every solver path: plain Gauss-Seidel, NNCG, and
// the parallel sweep at 2 threads, cut into slabs (the column, the pour) or coloured (a single
// box, too short for slabs). Units: the paper's non-dimensional ones (g = 1).
#include <algorithm>
#include <cmath>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "crush/dynamics/world.h"
#include "support/grain_lattice.h"
#include "support/world_settings.h"

namespace crush::dynamics {
namespace {

struct SolverPath {
  std::string name;
  SolverAcceleration acceleration;
  int threads;
};

class SolverPaths : public ::testing::TestWithParam<SolverPath> {
 protected:
  WorldSettings settings(double mu) const {
    WorldSettings s = testing::world_settings();
    s.time_step = testing::kPaperTimeStep;
    s.grain_friction = mu;
    s.wall_friction = mu;
    s.solver.acceleration = GetParam().acceleration;
    s.solver.threads = GetParam().threads;
    s.solver.contacts_per_thread = 1;  // share even these small problems among the threads
    return s;
  }
};

Body box_body(double lx, double ly, double lz, const Vec3& center, double density = 1.0) {
  auto box = geometry::ConvexPolyhedron::box(lx, ly, lz).value();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = center;
  return make_grain(box.transformed(pose), density).value();
}

// Eight boxes: tall enough for the parallel sweep to cut the column into four slabs.
TEST_P(SolverPaths, ColumnOfBoxesCarriesTheWeightAboveEachInterface) {
  constexpr int kBoxes = 8;
  World world(settings(0.3), Container{});
  for (int k = 0; k < kBoxes; ++k)
    world.add_body(box_body(1.0, 1.0, 1.0, Vec3(0, 0, 0.5 + k * (1.0 + 1e-4) + 1e-4)));
  const double weight = world.bodies()[0].mass;
  SweepOrder order = SweepOrder::kSequential;
  for (int step = 0; step < 3000; ++step) {
    Result<StepReport> report = world.step();
    ASSERT_TRUE(report.ok());
    order = report->solver.order;
  }
  EXPECT_EQ(order, GetParam().threads > 1 ? SweepOrder::kSlabs : SweepOrder::kSequential);
  std::vector<double> carried(kBoxes, 0.0);
  for (const ContactRecord& c : world.contacts()) {
    if (c.normal.z() > 0.5)
      carried[c.body_b] += c.impulse.z() / world.settings().time_step;
  }
  for (int k = 0; k < kBoxes; ++k)
    EXPECT_NEAR(carried[k] / (weight * (kBoxes - k)), 1.0, 1e-4) << "interface below box " << k;
}

// The same column with its fourth box a thousand times lighter than the others: its contacts
// are solved as one block (light_body_blocks.h), and every interface still carries exactly
// the weight above it. Steps at the sweep cap are recorded, not asserted (2026-12-17, 3 000
// steps): plain Gauss-Seidel 923 with the blocks and 2 965 without; NNCG 1 and 1 213; NNCG at
// 2 threads 1 and 1 056.
TEST_P(SolverPaths, AColumnWithABoxAThousandTimesLighterCarriesTheWeightAboveEachInterface) {
  constexpr int kBoxes = 8;
  constexpr int kLight = 3;
  World world(settings(0.3), Container{});
  for (int k = 0; k < kBoxes; ++k) {
    world.add_body(box_body(1.0, 1.0, 1.0, Vec3(0, 0, 0.5 + k * (1.0 + 1e-4) + 1e-4),
                            k == kLight ? 1e-3 : 1.0));
  }
  std::int64_t block_solves = 0;
  int capped = 0;
  for (int step = 0; step < 3000; ++step) {
    Result<StepReport> report = world.step();
    ASSERT_TRUE(report.ok());
    block_solves += report->solver.block_solves;
    capped += !report->solver.converged;
  }
  EXPECT_GT(block_solves, 0);
  RecordProperty("capped_steps", std::to_string(capped));
  std::vector<double> carried(kBoxes, 0.0);
  for (const ContactRecord& c : world.contacts()) {
    if (c.normal.z() > 0.5)
      carried[c.body_b] += c.impulse.z() / world.settings().time_step;
  }
  double above = 0.0;
  for (int k = kBoxes - 1; k >= 0; --k) {
    above += world.bodies()[k].mass;
    EXPECT_NEAR(carried[k] / above, 1.0, 1e-4) << "interface below box " << k;
  }
}

TEST_P(SolverPaths, FrictionHoldsBelowMuMgAndSlidesAboveIt) {
  const double mu = 0.3;
  for (const double load : {0.2, 0.5}) {
    World world(settings(mu), Container{});  // one body: the coloured sweep at 2 threads
    world.add_body(box_body(1.0, 1.0, 0.5, Vec3(0, 0, 0.25)));
    for (int step = 0; step < 100; ++step)
      ASSERT_TRUE(world.step().ok());
    world.bodies()[0].applied_force = Vec3(load * world.bodies()[0].mass, 0, 0);
    const double x0 = world.bodies()[0].position.x();
    const double v0 = world.bodies()[0].velocity.x();
    const int steps = 2000;
    for (int step = 0; step < steps; ++step)
      ASSERT_TRUE(world.step().ok());
    if (load < mu) {
      EXPECT_LT(std::abs(world.bodies()[0].position.x() - x0), 1e-9);
    } else {
      const double acceleration =
          (world.bodies()[0].velocity.x() - v0) / (steps * world.settings().time_step);
      EXPECT_NEAR(acceleration / (load - mu), 1.0, 0.01);
    }
  }
}

// Coulomb's law through a light body's block (light_body_blocks.h): a box pinched between the
// floor and a box a thousand times heavier. Pushed below mu M g, nothing moves. Pushed above it,
// the heavy box slides over the light one at (F - mu M g) / M, and the light box, which its
// floor holds up to mu (M + m) g, stays where it is.
TEST_P(SolverPaths, ALightBoxUnderAHeavyOneHoldsBelowMuMgAndTheHeavyOneSlidesAboveIt) {
  const double mu = 0.3;
  for (const double load : {0.2, 0.5}) {
    SCOPED_TRACE("load " + std::to_string(load) + " M g");
    World world(settings(mu), Container{});
    const int light = world.add_body(
        box_body(1.2, 1.2, 0.1, Vec3(0, 0, 0.05 + 1e-4), 5e-4 / (1.2 * 1.2 * 0.1)));
    const int heavy = world.add_body(box_body(1.0, 1.0, 0.5, Vec3(0, 0, 0.35 + 2e-4)));
    ASSERT_NEAR(world.bodies()[light].mass / world.bodies()[heavy].mass, 1e-3, 1e-9);
    for (int step = 0; step < 200; ++step)
      ASSERT_TRUE(world.step().ok());
    const double mass = world.bodies()[heavy].mass;
    world.bodies()[heavy].applied_force = Vec3(load * mass, 0, 0);  // g = 1
    const Vec3 heavy_start = world.bodies()[heavy].position;
    const Vec3 light_start = world.bodies()[light].position;
    const double v0 = world.bodies()[heavy].velocity.x();
    std::int64_t block_solves = 0;
    const int steps = 2000;
    for (int step = 0; step < steps; ++step) {
      Result<StepReport> report = world.step();
      ASSERT_TRUE(report.ok());
      block_solves += report->solver.block_solves;
    }
    EXPECT_GT(block_solves, 0);
    EXPECT_LT((world.bodies()[light].position - light_start).norm(), 1e-9);
    if (load < mu) {
      EXPECT_LT((world.bodies()[heavy].position - heavy_start).norm(), 1e-9);
    } else {
      const double acceleration =
          (world.bodies()[heavy].velocity.x() - v0) / (steps * world.settings().time_step);
      EXPECT_NEAR(acceleration / (load - mu), 1.0, 0.01);
    }
  }
}

// A pour of 60 grains, three layers in the paper's cylinder: the energy (kinetic + potential)
// never grows, the grains land and lose their energy, and every step converges.
TEST_P(SolverPaths, PouredGrainsNeverGainEnergyAndEveryStepConverges) {
  World world(settings(0.4), Container{0.0, std::nullopt, collision::CylinderWall{0, 0, 7.0}});
  testing::add_lattice_of_grains(world, 60, 7.0, 3);
  auto energy = [&] {
    double e = 0.0;
    for (const Body& b : world.bodies())
      e += b.kinetic_energy() + b.mass * b.position.z();  // g = 1
    return e;
  };
  double previous = energy();
  const double start = previous;
  double peak_kinetic = 0.0, kinetic = 0.0;
  int capped = 0;
  SweepOrder order = SweepOrder::kSequential;
  for (int step = 0; step < 3000; ++step) {
    Result<StepReport> report = world.step();
    ASSERT_TRUE(report.ok()) << report.error().message;
    capped += !report->solver.converged;
    order = report->solver.order;
    const double now = energy();
    ASSERT_LT(now, previous + 1e-6 * start) << "step " << step;
    previous = now;
    kinetic = report->kinetic_energy;
    peak_kinetic = std::max(peak_kinetic, kinetic);
  }
  EXPECT_LT(kinetic, 0.5 * peak_kinetic);  // landed and losing its energy
  EXPECT_EQ(capped, 0);
  // The pour is wider than tall: the slabs cut across the cylinder.
  EXPECT_EQ(order, GetParam().threads > 1 ? SweepOrder::kSlabs : SweepOrder::kSequential);
}

INSTANTIATE_TEST_SUITE_P(
    AllPaths, SolverPaths,
    ::testing::Values(SolverPath{"GaussSeidel", SolverAcceleration::kNone, 1},
                      SolverPath{"Nncg", SolverAcceleration::kNonsmoothConjugateGradient, 1},
                      SolverPath{"NncgTwoThreads",
                                 SolverAcceleration::kNonsmoothConjugateGradient, 2}),
    [](const ::testing::TestParamInfo<SolverPath>& path) { return path.param.name; });

// The parallel sweep is deterministic for a given thread count: the team gives the state that
// the same plan swept by the caller alone gives (a problem too small to share), run after run.
// Boxes stacked with offsets push on each other from the first step, so the order of the
// sweep shows in the state: the 1-thread natural order must give another one.
class ParallelSweep : public ::testing::TestWithParam<std::tuple<int, SweepOrder>> {};

TEST_P(ParallelSweep, AThreadCountGivesOneStateWithOrWithoutItsTeam) {
  const auto [boxes, expected_order] = GetParam();
  auto run = [&, boxes = boxes](int threads, int contacts_per_thread, SweepOrder* order) {
    WorldSettings s = testing::world_settings();
    s.time_step = testing::kPaperTimeStep;
    s.grain_friction = 0.4;
    s.solver.threads = threads;
    s.solver.contacts_per_thread = contacts_per_thread;
    s.solver.acceleration = SolverAcceleration::kNonsmoothConjugateGradient;
    World world(s, Container{});
    for (int k = 0; k < boxes; ++k) {
      const double shift = 0.2 * ((k % 3) - 1);
      world.add_body(box_body(1.0, 1.0, 1.0, Vec3(shift, -shift, 0.5 + k * (1.0 + 1e-4) + 1e-4)));
    }
    for (int step = 0; step < 300; ++step) {
      Result<StepReport> report = world.step();
      EXPECT_TRUE(report.ok());
      if (report.ok() && report->solver.sweeps > 0)
        *order = report->solver.order;
    }
    return world.state_hash();
  };
  SweepOrder team_order = SweepOrder::kSequential, alone_order = SweepOrder::kSequential;
  SweepOrder natural_order = SweepOrder::kSequential;
  const std::uint64_t team = run(2, 1, &team_order);
  EXPECT_EQ(run(2, 1, &team_order), team) << "run after run";
  EXPECT_EQ(run(2, 1 << 30, &alone_order), team) << "the team against the caller alone";
  EXPECT_NE(run(1, 1, &natural_order), team) << "the scene must be sensitive to the order";
  EXPECT_EQ(team_order, expected_order);
  EXPECT_EQ(alone_order, expected_order);
}

INSTANTIATE_TEST_SUITE_P(TallAndShort, ParallelSweep,
                         ::testing::Values(std::tuple{8, SweepOrder::kSlabs},
                                           std::tuple{3, SweepOrder::kColoured}));

}  // namespace
}  // namespace crush::dynamics
