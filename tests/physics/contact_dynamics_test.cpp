// Physical invariants of the contact dynamics (issue: NSCD for convex polyhedra).
// Units: the paper's non-dimensional ones (length l_c, density rho_c, acceleration a_c), so
// g = 1 and the paper's time step 5e-5 s is 9.9e-4 t_c.
#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "crush/common/random.h"
#include "crush/dynamics/world.h"
#include "crush/geometry/grain_generator.h"
#include "support/world_settings.h"

namespace crush::dynamics {
namespace {

constexpr double kPaperTimeStep = 5e-5 / 0.050508;  // 5e-5 s in units of t_c = sqrt(l_c / a_c)

Body box_body(double lx, double ly, double lz, const Vec3& center, double density = 1.0) {
  auto box = geometry::ConvexPolyhedron::box(lx, ly, lz).value();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = center;
  return make_grain(box.transformed(pose), density).value();
}

WorldSettings settings_with(double wall_friction, double grain_friction) {
  WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  settings.wall_friction = wall_friction;
  settings.grain_friction = grain_friction;
  return settings;
}

double highest_point(const World& world) {
  double top = -INFINITY;
  for (const Body& body : world.bodies()) {
    for (const Vec3& v : body.shape->polyhedron.vertices())
      top = std::max(top, (body.pose() * v).z());
  }
  return top;
}

double lowest_gap(const World& world) {
  double lowest = INFINITY;
  for (const ContactRecord& c : world.contacts())
    lowest = std::min(lowest, c.gap);
  return lowest;
}

TEST(ContactDynamics, BoxRestingOnThePlateCarriesItsWeightWithoutDrift) {
  World world(settings_with(0.3, 0.3), Container{});
  world.add_body(box_body(1.0, 0.8, 0.6, Vec3(0.1, -0.2, 0.3 + 1e-4)));
  const double weight = world.bodies()[0].mass;  // g = 1
  Vec3 settled_position = Vec3::Zero();
  for (int step = 0; step < 10000; ++step) {
    Result<StepReport> report = world.step();
    ASSERT_TRUE(report.ok()) << report.error().message;
    if (step == 200)
      settled_position = world.bodies()[0].position;
    if (step >= 200) {
      ASSERT_NEAR(report->wall_force[kBottomPlate].z() / weight, 1.0, 1e-6) << "step " << step;
      ASSERT_GT(lowest_gap(world), -1e-3 * 0.6);
    }
  }
  EXPECT_LT((world.bodies()[0].position - settled_position).norm(), 1e-6 * 0.6);
  EXPECT_LT(world.bodies()[0].velocity.norm(), 1e-9);
}

// The column of boxes and friction's hold and slide run on every solver path in
// solver_variants_test.cpp.

TEST(ContactDynamics, FreeFlightConservesMomentumAngularMomentumAndEnergy) {
  WorldSettings settings = settings_with(0.3, 0.3);
  settings.gravity = Vec3::Zero();
  World world(settings, Container{-1e6, std::nullopt, std::nullopt});
  Rng rng(12);
  auto grain = geometry::random_ellipsoid_grain({1.0, 0.7, 0.4, 20}, rng).value();
  Body body = make_grain(grain, 1.0).value();
  body.velocity = Vec3(0.3, -0.1, 0.2);
  // Spin close to the intermediate principal axis: the unstable one, so the grain tumbles.
  body.angular_velocity = body.orientation * Vec3(0.05, 3.0, 0.05);
  world.add_body(body);
  const Vec3 momentum0 = body.mass * body.velocity;
  const Vec3 angular_momentum0 = body.angular_momentum();
  const double energy0 = body.kinetic_energy();
  double worst_angular = 0.0, worst_energy = 0.0, least_alignment = 1.0;
  for (int step = 0; step < 10000; ++step) {
    ASSERT_TRUE(world.step().ok());
    const Body& b = world.bodies()[0];
    ASSERT_LT((b.mass * b.velocity - momentum0).norm(), 1e-12 * momentum0.norm());
    worst_angular = std::max(worst_angular, (b.angular_momentum() - angular_momentum0).norm() /
                                                angular_momentum0.norm());
    worst_energy = std::max(worst_energy, std::abs(b.kinetic_energy() / energy0 - 1.0));
    const Vec3 spin = b.orientation.conjugate() * b.angular_velocity;  // body frame
    least_alignment =
        std::min(least_alignment, spin.normalized().dot(Vec3(0.05, 3.0, 0.05).normalized()));
  }
  EXPECT_LT(worst_angular, 1e-4);
  EXPECT_LT(worst_energy, 1e-4);
  // The body really tumbled: its spin in the body frame flipped (Dzhanibekov).
  EXPECT_LT(least_alignment, 0.0);
}

TEST(ContactDynamics, DroppedGrainComesToRestWithoutGainingEnergy) {
  World world(settings_with(0.3, 0.3), Container{});
  Rng rng(21);
  auto grain = geometry::random_ellipsoid_grain({1.0, 0.9, 0.85, 20}, rng).value();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = geometry::random_rotation(rng).toRotationMatrix();
  pose.translation() = Vec3(0, 0, 1.5);
  world.add_body(make_grain(grain.transformed(pose), 1.0).value());
  auto total_energy = [&] {
    const Body& b = world.bodies()[0];
    return b.kinetic_energy() + b.mass * b.position.z();  // g = 1, potential zero at the plate
  };
  const double initial_potential = total_energy();
  double previous = initial_potential;
  for (int step = 0; step < 8000; ++step) {
    ASSERT_TRUE(world.step().ok());
    const double energy = total_energy();
    ASSERT_LE(energy - previous, 1e-9 * initial_potential) << "step " << step;
    previous = energy;
  }
  EXPECT_LT(world.bodies()[0].kinetic_energy(), 1e-8 * initial_potential);
}

TEST(ContactDynamics, GrainUnderDisplacementControlTransmitsThePlateForceQuasiStatically) {
  WorldSettings settings = settings_with(0.0, 0.3);  // the paper's frictionless plates
  World world(settings, Container{});
  Rng rng(21);
  auto grain = geometry::random_ellipsoid_grain({1.0, 0.9, 0.85, 20}, rng).value();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = geometry::random_rotation(rng).toRotationMatrix();
  pose.translation() = Vec3(0, 0, 1.0);
  world.add_body(make_grain(grain.transformed(pose), 1.0).value());
  for (int step = 0; step < 3000; ++step)
    ASSERT_TRUE(world.step().ok());  // settle
  const Body& body = world.bodies()[0];
  double top = -INFINITY;
  for (const Vec3& v : body.shape->polyhedron.vertices())
    top = std::max(top, (body.pose() * v).z());
  TopPlate plate;
  plate.mode = TopPlateMode::kKinematic;
  plate.velocity = -2.5e-4 / 0.025 * 0.050508;  // the paper's 2.5e-4 m/s in l_c / t_c
  plate.height = top + 1e-5;
  ASSERT_TRUE(world.place_top_plate(plate).ok());
  const double weight = body.mass;  // g = 1
  int loaded_steps = 0;
  for (int step = 0; step < 400; ++step) {
    Result<StepReport> report = world.step();
    ASSERT_TRUE(report.ok()) << report.error().message;
    const double top_force = -report->wall_force[kTopPlate].z();
    const double bottom_force = report->wall_force[kBottomPlate].z();
    // Past the impact transient the squeezed grain turns slowly (kinetic energy ~1e-5 of its
    // weight times its size): the bottom plate carries the top plate's force plus the weight.
    if (step >= 40 && report->solver.converged) {
      ASSERT_GT(top_force, weight);
      ASSERT_NEAR((bottom_force - weight) / top_force, 1.0, 0.01) << "step " << step;
      ++loaded_steps;
    }
  }
  EXPECT_GT(loaded_steps, 300);
}

TEST(ContactDynamics, DrivenPlateFollowsItsCrossheadWhenNothingResists) {
  World world(settings_with(0.0, 0.3), Container{});
  TopPlate plate;
  plate.mode = TopPlateMode::kDriven;
  plate.height = 5.0;
  plate.velocity = -0.2;
  plate.mass = 25.0;
  plate.machine_stiffness = 1e8 / (0.38281 / 0.025);  // 1e8 N/m in F_c / l_c
  ASSERT_TRUE(world.place_top_plate(plate).ok());
  for (int step = 0; step < 2000; ++step)
    ASSERT_TRUE(world.step().ok());
  // The crosshead carries the plate's weight, so the spring never stretches.
  EXPECT_NEAR(world.top_plate_height(), 5.0 - 0.2 * world.time(), 1e-10);
  EXPECT_NEAR(world.top_plate_velocity(), -0.2, 1e-10);
}

// A rigid grain squeezed between the bottom plate and a plate that must move has no finite
// contact impulse; through the machine's spring it has one, and the force grows at k |v|.
TEST(ContactDynamics, DrivenPlateOnAJammedGrainBuildsForceAtTheMachineStiffness) {
  const double stiffness = 1e8 / (0.38281 / 0.025);  // 1e8 N/m in F_c / l_c
  const double speed = 2.5e-4 / 0.025 * 0.050508;    // the paper's 2.5e-4 m/s in l_c / t_c
  for (const TopPlateMode mode : {TopPlateMode::kKinematic, TopPlateMode::kDriven}) {
    WorldSettings settings = settings_with(0.3, 0.3);  // friction: the grain cannot slip out
    if (mode == TopPlateMode::kKinematic)
      settings.solver.max_sweeps = 300;  // it can only end there: spare the time
    World world(settings, Container{});
    world.add_body(box_body(1.0, 1.0, 1.0, Vec3(0, 0, 0.5 + 1e-4)));
    for (int step = 0; step < 300; ++step)
      ASSERT_TRUE(world.step().ok());  // settle
    TopPlate plate;
    plate.mode = mode;
    plate.velocity = -speed;
    plate.height = highest_point(world) + 1e-6;
    plate.mass = 25.0;
    plate.machine_stiffness = stiffness;
    ASSERT_TRUE(world.place_top_plate(plate).ok());
    const double weight = world.bodies()[0].mass;
    int capped = 0;
    double first_loaded_time = -1.0, first_force = 0.0, force = 0.0, time = 0.0;
    for (int step = 0; step < 400; ++step) {
      Result<StepReport> report = world.step();
      ASSERT_TRUE(report.ok()) << report.error().message;
      capped += !report->solver.converged;
      force = -report->wall_force[kTopPlate].z();
      time = report->time;
      if (first_loaded_time < 0.0 && force > 10.0 * weight) {
        first_loaded_time = time;
        first_force = force;
      }
      if (mode == TopPlateMode::kDriven && force > 10.0 * weight) {
        ASSERT_NEAR((report->wall_force[kBottomPlate].z() - weight) / force, 1.0, 1e-3);
      }
    }
    if (mode == TopPlateMode::kKinematic) {
      EXPECT_GT(capped, 300) << "a rigid plate on a rigid column should jam";
    } else {
      EXPECT_EQ(capped, 0);
      ASSERT_GT(first_loaded_time, 0.0);
      const double rate = (force - first_force) / (time - first_loaded_time);
      EXPECT_NEAR(rate / (stiffness * speed), 1.0, 0.02);
    }
  }
}

TEST(ContactDynamics, FrictionlessScenesNeverEnterTheConeSolver) {
  for (const double mu : {0.0, 0.3}) {
    World world(settings_with(mu, mu), Container{});
    world.add_body(box_body(1.0, 1.0, 1.0, Vec3(0, 0, 0.5 + 1e-4)));
    world.bodies()[0].applied_force = Vec3(0.1, 0.0, 0.0);
    std::int64_t cone_solves = 0;
    for (int step = 0; step < 50; ++step) {
      Result<StepReport> report = world.step();
      ASSERT_TRUE(report.ok());
      cone_solves += report->solver.cone_solves;
    }
    if (mu == 0.0) {
      EXPECT_EQ(cone_solves, 0);
    } else {
      EXPECT_GT(cone_solves, 0);
    }
  }
}

TEST(ContactDynamics, SameSetupAndSeedGiveTheSameStateHash) {
  auto run = [] {
    World world(settings_with(0.3, 0.3), Container{});
    Rng rng(77);
    auto grain = geometry::random_ellipsoid_grain({1.0, 0.9, 0.85, 20}, rng).value();
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = geometry::random_rotation(rng).toRotationMatrix();
    pose.translation() = Vec3(0, 0, 1.2);
    world.add_body(make_grain(grain.transformed(pose), 1.0).value());
    for (int step = 0; step < 1500; ++step)
      EXPECT_TRUE(world.step().ok());
    return world.state_hash();
  };
  EXPECT_EQ(run(), run());
}

TEST(ContactDynamics, InvalidSettingsNameTheField) {
  WorldSettings settings = testing::world_settings();
  settings.theta = 0.3;
  EXPECT_NE(validate(settings).error().message.find("theta"), std::string::npos);
  settings = testing::world_settings();
  settings.time_step = -1.0;
  EXPECT_NE(validate(settings).error().message.find("time_step"), std::string::npos);
  settings = testing::world_settings();
  settings.grain_friction = -0.1;
  EXPECT_NE(validate(settings).error().message.find("grain_friction"), std::string::npos);
  EXPECT_TRUE(validate(testing::world_settings()).ok());
  // The physics has no defaults in the engine: a field nobody set is refused by name.
  const Status unset = validate(WorldSettings{});
  ASSERT_FALSE(unset.ok());
  EXPECT_EQ(unset.error().message, "gravity: not set (the scene sets it)");
  settings = testing::world_settings();
  settings.wall_friction = kUnset;
  EXPECT_EQ(validate(settings).error().message, "wall_friction: not set (the scene sets it)");
}

}  // namespace
}  // namespace crush::dynamics
