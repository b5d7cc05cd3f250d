#include "grain_lattice.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "crush/common/random.h"
#include "crush/geometry/grain_generator.h"

namespace crush::testing {

void add_lattice_of_grains(dynamics::World& world, int count, double radius, std::uint64_t seed) {
  Rng rng(seed);
  const double spacing = 2.3;
  std::vector<dynamics::Vec3> sites;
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
    Eigen::Isometry3d orientation = Eigen::Isometry3d::Identity();
    orientation.linear() = geometry::random_rotation(rng).toRotationMatrix();
    dynamics::Body body = dynamics::make_grain(grain.transformed(orientation), 1.0).value();
    body.position = sites[i];
    world.add_body(std::move(body));
  }
}

double highest_vertex(const dynamics::World& world) {
  return world.highest_grain_point();
}

}  // namespace crush::testing
