// Scene module: which effects a run simulates, decided once from the scene.
//
// plan() reads a scene and says which stages exist (docs/architecture.md, "Stage plan").
// Simulation builds its world and its outputs from the plan, the job service and the local
// runner keep what it lists, and summary.json and `crush show` print it: nothing else decides
// whether an effect runs. An effect that is off costs nothing: its stage is never entered, and
// Simulation::stage_counts() counts the entries so that tests can show it.
#pragma once

#include <string>
#include <vector>

#include "crush/scene/scene_spec.h"

namespace crush::scene {

struct StagePlan {
  double gravity = 0.0;         // m/s^2 along -z; 0: no gravity field at all
  bool deposition = false;      // grains fall and relax before loading (preparation.deposit)
  bool side_wall = false;       // the cylinder and its contact detection
  LoadMode top_plate = LoadMode::kDisplacement;  // driven through the machine's spring, or by force
  bool friction = false;        // a friction coefficient > 0; else the normal-only solve
  bool fracture = false;        // grain stress evaluated and grains split while loading
  bool psd = false;             // PSD snapshots (outputs.psd_heights, outputs.psd_loads)
  bool network = false;         // contact-network snapshots (outputs.network_loads)
  bool snapshots = false;       // ParaView snapshots (outputs.snapshot_interval)
  bool fragment_table = false;  // the fragment table is kept: fracture and outputs.fragment_table

  bool operator==(const StagePlan&) const = default;
};

StagePlan plan(const SceneSpec& scene);

// One entry per effect that runs, in the order of the struct ("gravity 9.8 m/s^2", "side wall",
// "displacement-driven plate", ...), then "off: ..." listing the ones that do not.
std::vector<std::string> describe(const StagePlan& plan);
// The same entries on one line, separated by ", ".
std::string describe_line(const StagePlan& plan);

// How many times a run entered the stages that the plan can switch off (Simulation).
struct StageCounts {
  std::int64_t gravity_steps = 0;        // steps that added gravity to the free velocities
  std::int64_t side_wall_tests = 0;      // grain-cylinder contact tests
  std::int64_t cone_solves = 0;          // frictional local solves
  std::int64_t stress_evaluations = 0;   // fracture passes (grain stress and criterion)
  std::int64_t psd_evaluations = 0;      // PSD snapshots taken
  std::int64_t network_evaluations = 0;  // network snapshots taken
};

}  // namespace crush::scene
