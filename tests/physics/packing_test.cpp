// Many grains: pouring into the cylinder and force-controlled compression of a small bed.
#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "crush/common/random.h"
#include "crush/dynamics/world.h"
#include "crush/geometry/grain_generator.h"
#include "support/grain_lattice.h"
#include "support/world_settings.h"

namespace crush::dynamics {
namespace {

using testing::add_lattice_of_grains;
using testing::highest_vertex;
using testing::kPaperTimeStep;

double farthest_vertex_radius(const World& world) {
  double farthest = 0.0;
  for (const Body& body : world.bodies()) {
    const Eigen::Isometry3d pose = body.pose();
    for (const Vec3& v : body.shape->polyhedron.vertices()) {
      const Vec3 w = pose * v;
      farthest = std::max(farthest, std::hypot(w.x(), w.y()));
    }
  }
  return farthest;
}

TEST(Packing, PouredGrainsNeverLeaveTheCylinder) {
  const double radius = 5.0;  // the paper's single-grain cylinder, 0.125 m / l_c
  WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  settings.grain_friction = 0.4;
  World world(settings, Container{0.0, std::nullopt, collision::CylinderWall{0.0, 0.0, radius}});
  add_lattice_of_grains(world, 200, radius, 3);
  double worst = 0.0;
  for (int step = 0; step < 6000; ++step) {
    Result<StepReport> report = world.step();
    ASSERT_TRUE(report.ok()) << report.error().message;
    worst = std::max(worst, farthest_vertex_radius(world));
    ASSERT_LE(worst, radius + 1e-3 * 2.0) << "step " << step;
  }
  // The grains did fall and touch each other and the wall.
  int grain_contacts = 0, wall_contacts = 0;
  for (const ContactRecord& c : world.contacts()) {
    (c.body_a >= 0 ? grain_contacts : wall_contacts) += 1;
  }
  EXPECT_GT(grain_contacts, 50);
  EXPECT_GT(wall_contacts, 5);
}

TEST(Packing, PouringIsBitwiseReproducible) {
  auto run = [] {
    WorldSettings settings = testing::world_settings();
    settings.time_step = kPaperTimeStep;
    World world(settings, Container{0.0, std::nullopt, collision::CylinderWall{0.0, 0.0, 4.0}});
    add_lattice_of_grains(world, 30, 4.0, 9);
    for (int step = 0; step < 1500; ++step)
      EXPECT_TRUE(world.step().ok());
    return world.state_hash();
  };
  EXPECT_EQ(run(), run());
}

}  // namespace
}  // namespace crush::dynamics

namespace crush::dynamics {
namespace {

TEST(Packing, ForceControlledPlateCarriesTheAppliedLoadAndNeverPassesThroughAGrain) {
  const double radius = 4.5;
  WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  settings.grain_friction = 0.4;
  World world(settings, Container{0.0, std::nullopt, collision::CylinderWall{0.0, 0.0, radius}});
  add_lattice_of_grains(world, 50, radius, 5);
  double bed_weight = 0.0;  // g = 1
  for (const Body& b : world.bodies())
    bed_weight += b.mass;
  for (int step = 0; step < 5000; ++step)
    ASSERT_TRUE(world.step().ok());  // deposition

  // The paper's ramp, 1.2 kN/s = 158 F_c / t_c, on a 0.2 kg plate (5 m_c), starting at rest
  // just above the bed; 6000 steps reach about 940 F_c, ten bed weights.
  const int loading_steps = 6000;
  TopPlate plate;
  plate.mode = TopPlateMode::kForce;
  plate.mass = 5.0;
  plate.height = highest_vertex(world) + 0.01;
  plate.force_rate = 1200.0 / 0.38281 * 0.050508;
  ASSERT_TRUE(world.place_top_plate(plate).ok());
  double carried_impulse = 0.0;
  double applied_impulse = 0.0;
  for (int step = 0; step < loading_steps; ++step) {
    Result<StepReport> report = world.step();
    ASSERT_TRUE(report.ok()) << report.error().message;
    ASSERT_LE(highest_vertex(world), world.top_plate_height() + 1e-3 * 2.0) << "step " << step;
    if (step > 5 * loading_steps / 6) {
      // Applied: the ramp at the step's theta point plus the plate's weight.
      const double t = (step + settings.theta) * settings.time_step;
      applied_impulse += (plate.force_rate * t + plate.mass) * settings.time_step;
      carried_impulse += -report->wall_force[kTopPlate].z() * settings.time_step;
    }
  }
  // The load really grew past five bed weights, and over the last sixth the plate has come to
  // rest on the bed (the test's main claims are this and the pass-through check above). The
  // rigid grains rearrange under the ramp until about step 4700: the plate still moves at
  // 0.06 l_c / t_c at step 4000, and its momentum change would show in a longer window. Given
  // the plate's equation of motion, carried = applied - M dv over the window; the ratio below
  // checks that the plate's momentum change there is negligible, i.e. the bed carries the load.
  EXPECT_GT(applied_impulse / (loading_steps / 6 * settings.time_step), 5.0 * bed_weight);
  EXPECT_LT(std::abs(world.top_plate_velocity()), 1e-2);
  EXPECT_NEAR(carried_impulse / applied_impulse, 1.0, 1e-4);
}

}  // namespace
}  // namespace crush::dynamics
