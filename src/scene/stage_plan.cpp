#include "crush/scene/stage_plan.h"

#include <cstdio>

namespace crush::scene {

StagePlan plan(const SceneSpec& scene) {
  StagePlan p;
  p.gravity = scene.gravity;
  p.deposition = scene.preparation.deposit;
  p.side_wall = scene.container.cylinder_radius > 0.0;
  p.top_plate = scene.loading.mode;
  // The wall friction acts only where there is a wall to touch; the plates take it too.
  p.friction = scene.material.grain_friction > 0.0 || scene.material.wall_friction > 0.0;
  p.fracture = scene.fracture.has_value();
  p.psd = !scene.outputs.psd_heights.empty() || !scene.outputs.psd_loads.empty();
  p.network = !scene.outputs.network_loads.empty();
  p.snapshots = scene.outputs.snapshot_interval.has_value();
  p.fragment_table = p.fracture && scene.outputs.fragment_table;
  return p;
}

std::vector<std::string> describe(const StagePlan& p) {
  std::vector<std::string> on;
  std::string off;
  const auto add = [&](bool runs, std::string name) {
    if (runs)
      on.push_back(std::move(name));
    else
      off += (off.empty() ? "" : ", ") + name;
  };
  char gravity[48];
  std::snprintf(gravity, sizeof gravity, "gravity %g m/s^2", p.gravity);
  add(p.gravity > 0.0, p.gravity > 0.0 ? gravity : "gravity");
  add(p.deposition, "deposition");
  add(p.side_wall, "side wall");
  on.push_back(p.top_plate == LoadMode::kDisplacement ? "displacement-driven plate"
                                                       : "force-controlled plate");
  add(p.friction, "friction");
  add(p.fracture, "fracture");
  add(p.psd, "psd");
  add(p.network, "network");
  add(p.snapshots, "snapshots");
  add(p.fragment_table, "fragment table");
  if (!off.empty())
    on.push_back("off: " + off);
  return on;
}

std::string describe_line(const StagePlan& p) {
  std::string line;
  for (const std::string& entry : describe(p))
    line += (line.empty() ? "" : ", ") + entry;
  return line;
}

}  // namespace crush::scene
