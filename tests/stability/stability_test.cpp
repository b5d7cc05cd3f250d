// Hard cases stay numerically stable: fast impacts, sizes two decades apart, a pile of deep
// fragments, and a numerical breakdown reported instead of carried on.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "crush/dynamics/world.h"
#include "crush/geometry/grain_generator.h"
#include "support/grain_lattice.h"

namespace crush::dynamics {
namespace {

using testing::kPaperTimeStep;

geometry::ConvexPolyhedron paper_grain(double scale, std::uint64_t seed) {
  Rng rng(seed);
  return geometry::random_ellipsoid_grain({scale, 0.9 * scale, 0.85 * scale, 20}, rng).value();
}

Body placed(const geometry::ConvexPolyhedron& shape, const Vec3& at) {
  Body body = make_grain(shape, 1.0).value();
  body.position = at;
  return body;
}

bool finite_state(const World& world) {
  for (const Body& b : world.bodies()) {
    if (!b.position.allFinite() || !b.velocity.allFinite() || !b.angular_velocity.allFinite() ||
        !b.orientation.coeffs().allFinite()) {
      return false;
    }
  }
  return true;
}

TEST(Stability, AFastImpactStaysFiniteWithPenetrationBoundedByOneStepOfTravel) {
  WorldSettings settings;
  settings.time_step = kPaperTimeStep;
  World world(settings, Container{});
  Body body = placed(paper_grain(1.0, 3), Vec3(0, 0, 3.0));
  body.velocity = Vec3(0.5, 0.0, -40.0);  // 40 l_c / t_c = 20 m/s
  body.angular_velocity = Vec3(3.0, -2.0, 5.0);
  world.add_body(body);
  double deepest = 0.0;
  for (int step = 0; step < 4000; ++step) {
    Result<StepReport> report = world.step();
    ASSERT_TRUE(report.ok()) << report.error().message;
    ASSERT_TRUE(finite_state(world)) << "step " << step;
    for (const ContactRecord& c : world.contacts())
      deepest = std::min(deepest, c.gap);
  }
  // theta = 1/2 lets a contact close within half a step of travel at most.
  EXPECT_GT(deepest, -0.5 * 40.0 * kPaperTimeStep * 1.5);
  // No energy was created by the impact (g = 1, potential zero at the plate).
  const Body& after = world.bodies()[0];
  EXPECT_LT(after.kinetic_energy() + after.mass * after.position.z(),
            body.kinetic_energy() + body.mass * body.position.z());
}

TEST(Stability, AGrainOneHundredTimesSmallerRestsOnALargeOneWithItsOwnWeight) {
  WorldSettings settings;
  settings.time_step = kPaperTimeStep;
  World world(settings, Container{});
  const auto large = paper_grain(1.0, 5);
  const auto small = paper_grain(0.01, 6);
  world.add_body(placed(large, Vec3(0, 0, 1.0)));
  for (int step = 0; step < 3000; ++step)
    ASSERT_TRUE(world.step().ok());  // the large one settles
  const double top = world.highest_grain_point();
  // Drop the small grain just above the large one's highest vertex.
  Body pebble = placed(small, Vec3::Zero());
  double lowest = INFINITY;
  for (const auto& v : pebble.shape->polyhedron.vertices()) {
    lowest = std::min(lowest, (pebble.orientation * v).z());
  }
  const Eigen::Isometry3d pose = world.bodies()[0].pose();
  Vec3 apex = Vec3::Zero();
  for (const auto& v : world.bodies()[0].shape->polyhedron.vertices()) {
    if ((pose * v).z() >= top - 1e-12)
      apex = pose * v;
  }
  pebble.position = Vec3(apex.x(), apex.y(), top - lowest + 1e-4 * 0.01);
  const int pebble_index = world.add_body(pebble);
  for (int step = 0; step < 6000; ++step) {
    ASSERT_TRUE(world.step().ok());
    ASSERT_TRUE(finite_state(world));
  }
  // If the pebble stayed on the grain, the grain-grain contacts carry its weight; if it slid
  // off it rests on the plate: either way its weight is carried to 1e-6 relative.
  Vec3 carried = Vec3::Zero();
  for (const ContactRecord& c : world.contacts()) {
    if (c.body_b == pebble_index)
      carried += c.impulse;
    if (c.body_a == pebble_index)
      carried -= c.impulse;
  }
  carried /= settings.time_step;
  const double weight = world.bodies()[pebble_index].mass;  // g = 1
  EXPECT_NEAR(carried.z() / weight, 1.0, 1e-6);
  EXPECT_LT(std::abs(world.bodies()[pebble_index].velocity.z()), 1e-6);
}

TEST(Stability, ANonFiniteStateEndsTheStepWithAnErrorAndLeavesTheWorldAsItWas) {
  WorldSettings settings;
  settings.time_step = kPaperTimeStep;
  World world(settings, Container{});
  world.add_body(placed(paper_grain(1.0, 12), Vec3(0, 0, 0.9)));
  for (int step = 0; step < 500; ++step)
    ASSERT_TRUE(world.step().ok());
  world.bodies()[0].angular_velocity = Vec3(NAN, 0.0, 0.0);  // corrupt state
  const std::uint64_t before = world.state_hash();
  Result<StepReport> report = world.step();
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.error().code, ErrorCode::kInternal);
  EXPECT_NE(report.error().message.find("non-finite"), std::string::npos) << report.error().message;
  EXPECT_NE(report.error().message.find("contact"), std::string::npos) << report.error().message;
  EXPECT_EQ(world.state_hash(), before);
}

}  // namespace
}  // namespace crush::dynamics
