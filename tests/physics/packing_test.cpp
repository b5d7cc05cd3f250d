// Many grains: pouring into the cylinder and force-controlled compression of a small bed.
#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "crush/common/random.h"
#include "crush/dynamics/world.h"
#include "crush/geometry/grain_generator.h"

namespace crush::dynamics {
namespace {

constexpr double kPaperTimeStep = 5e-5 / 0.050508;  // 5e-5 s in units of t_c

// Grains of the paper's shape (a = 1, b = 0.9, c = 0.85 in units of l_c) on a loose lattice
// inside a cylinder of radius `radius`, randomly oriented, starting at rest.
void add_lattice_of_grains(World& world, int count, double radius, std::uint64_t seed) {
  Rng rng(seed);
  const double spacing = 2.3;
  std::vector<Vec3> sites;
  for (int layer = 0; static_cast<int>(sites.size()) < count; ++layer) {
    for (double x = -radius; x <= radius; x += spacing) {
      for (double y = -radius; y <= radius; y += spacing) {
        if (std::hypot(x, y) + 1.2 < radius)
          sites.emplace_back(x, y, 1.2 + layer * spacing);
      }
    }
  }
  for (int i = 0; i < count; ++i) {
    auto grain = geometry::random_ellipsoid_grain({1.0, 0.9, 0.85, 20}, rng).value();
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = geometry::random_rotation(rng).toRotationMatrix();
    const Eigen::Isometry3d body_to_world = pose;
    const auto placed = grain.transformed(body_to_world);
    Body body = make_grain(placed, 1.0).value();
    body.position += sites[i] - body.position;
    world.add_body(std::move(body));
  }
}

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
  WorldSettings settings;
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
    WorldSettings settings;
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
