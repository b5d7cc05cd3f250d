// The world the engine's own tests and benchmarks run in. WorldSettings has no physics
// defaults (the scene spec holds the product's, scene_spec.h), so each test states its world:
// g = 1 along -z (the paper's unit), a step of 1e-3 t_c (about the paper's 5e-5 s), the
// midpoint rule, grain friction 0.3 and frictionless walls, unless it sets its own.
#pragma once

#include "crush/dynamics/world.h"

namespace crush::testing {

inline dynamics::WorldSettings world_settings() {
  dynamics::WorldSettings settings;
  settings.gravity = dynamics::Vec3(0.0, 0.0, -1.0);
  settings.time_step = 1e-3;
  settings.theta = 0.5;
  settings.grain_friction = 0.3;
  settings.wall_friction = 0.0;
  return settings;
}

}  // namespace crush::testing
