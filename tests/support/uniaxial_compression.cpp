#include "uniaxial_compression.h"

#include <algorithm>
#include <cmath>

#include "grain_lattice.h"
#include "support/world_settings.h"

namespace crush::testing {

FirstBreak compress_until_first_break(const geometry::EllipsoidGrainSpec& spec, std::uint64_t seed,
                                      const fracture::FractureSettings& fracture_settings,
                                      int ramp_steps, double time_step) {
  dynamics::WorldSettings settings = testing::world_settings();
  settings.time_step = time_step;
  settings.grain_friction = 0.3;
  settings.wall_friction = 0.0;
  dynamics::World world(settings, dynamics::Container{});
  Rng rng(seed);
  auto shape = geometry::random_ellipsoid_grain(spec, rng).value();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = geometry::random_rotation(rng).toRotationMatrix();
  dynamics::Body body = dynamics::make_grain(shape.transformed(pose), 1.0).value();
  double lowest = INFINITY, highest = -INFINITY;
  for (const auto& v : body.shape->polyhedron.vertices()) {
    const double z = (body.orientation * v).z();
    lowest = std::min(lowest, z);
    highest = std::max(highest, z);
  }
  body.position = dynamics::Vec3(0.0, 0.0, -lowest + 1e-3 * spec.a);
  world.add_body(std::move(body));
  const int settle_steps = static_cast<int>(1500 * kPaperTimeStep / time_step);
  for (int step = 0; step < settle_steps; ++step) {
    if (!world.step().ok())
      return {};
  }

  FirstBreak result;
  const dynamics::Body& grain = world.bodies()[0];
  result.diameter = grain.shape->diameter;
  const fracture::Strengths strength = fracture::strengths(fracture_settings, result.diameter,
                                                           fracture_settings.failure_probability);
  result.compressive_strength = strength.compressive;
  const double expected_force = strength.compressive * grain.shape->volume / (highest - lowest);
  dynamics::TopPlate plate;
  plate.mode = dynamics::TopPlateMode::kForce;
  plate.mass = 1.0;
  plate.height = highest_vertex(world) + 1e-4 * spec.a;
  plate.force_rate = expected_force / (ramp_steps * settings.time_step);
  if (!world.place_top_plate(plate).ok())
    return {};

  fracture::Fracture fracture(fracture_settings, world);
  for (int step = 0; step < 3 * ramp_steps; ++step) {
    Result<dynamics::StepReport> report = world.step();
    if (!report)
      return result;
    const Eigen::Matrix3d stress =
        fracture::grain_stresses(world, fracture_settings.branch_vector)[0];
    const double top_force = -report->wall_force[dynamics::kTopPlate].z();
    const fracture::PassSummary summary =
        fracture.apply(world, {report->step, plate.height - world.top_plate_height(), top_force});
    if (summary.splits > 0) {
      result.broke = true;
      result.sigma_zz = stress(2, 2);
      result.plate_force = top_force;
      result.mode = fracture.events().front().mode;
      result.loading_steps = step + 1;
      return result;
    }
  }
  return result;
}

}  // namespace crush::testing
