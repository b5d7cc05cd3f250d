// The stage plan (issue 15): one plan decides every effect, an effect that is off is never
// entered (counted, not timed), and gravity is a scene field with the paper's g as default.
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "crush/scene_io/scene_file.h"
#include "crush/scene/simulation.h"
#include "crush/scene/stage_plan.h"
#include "crush/scene/units.h"

namespace crush::scene {
namespace {

SceneSpec quick_single_grain() {
  Result<SceneSpec> scene =
      load_scene_file(std::string(CRUSH_SOURCE_DIR) + "/scenes/quick/single_grain.json");
  EXPECT_TRUE(scene.ok()) << (scene.ok() ? "" : scene.error().message);
  return scene.ok() ? *scene : SceneSpec{};
}

// The quick single grain with a PSD and a network snapshot as soon as the plate presses, and
// friction on the plates so that the one grain has frictional contacts.
SceneSpec every_effect() {
  SceneSpec scene = quick_single_grain();
  scene.material.wall_friction = 0.2;
  scene.outputs.psd_heights.clear();
  scene.outputs.psd_loads = {1.0};
  scene.outputs.network_loads = {1.0};
  scene.outputs.snapshot_interval = 1.0;
  return scene;
}

// The stage counts after `steps` steps.
StageCounts counts_after(const SceneSpec& scene, int steps) {
  Result<std::unique_ptr<Simulation>> sim = Simulation::create(scene);
  EXPECT_TRUE(sim.ok()) << (sim.ok() ? "" : sim.error().message);
  if (!sim.ok())
    return {};
  for (int i = 0; i < steps && (*sim)->phase() != Phase::kDone; ++i) {
    Result<Phase> phase = (*sim)->advance();
    EXPECT_TRUE(phase.ok()) << (phase.ok() ? "" : phase.error().message);
    if (!phase.ok())
      break;
  }
  return (*sim)->stage_counts();
}

// Preparation ends by 0.2 s (4 000 steps), and the plate presses within 600 more.
constexpr int kSteps = 6000;

TEST(StagePlan, FollowsTheSceneAndNamesWhatIsOff) {
  const SceneSpec scene = every_effect();
  const StagePlan all = plan(scene);
  EXPECT_EQ(all.gravity, units::kAcceleration);
  EXPECT_FALSE(all.deposition);  // the quick grain rests on its lowest vertex
  EXPECT_TRUE(all.side_wall);
  EXPECT_EQ(all.top_plate, LoadMode::kDisplacement);
  EXPECT_TRUE(all.friction && all.fracture && all.psd && all.network && all.snapshots &&
              all.fragment_table);
  EXPECT_EQ(describe_line(all),
            "gravity 9.8 m/s^2, side wall, displacement-driven plate, friction, fracture, psd, "
            "network, snapshots, fragment table, off: deposition");

  SceneSpec bare = scene;
  bare.gravity = 0.0;
  bare.container.cylinder_radius = 0.0;
  bare.material.grain_friction = 0.0;
  bare.material.wall_friction = 0.0;
  bare.fracture.reset();  // and so no fragment table, though outputs.fragment_table is true
  bare.outputs = OutputsSpec{};
  EXPECT_EQ(describe_line(plan(bare)),
            "displacement-driven plate, off: gravity, deposition, side wall, friction, fracture, "
            "psd, network, snapshots, fragment table");
}

TEST(StagePlan, AnEffectSwitchedOffIsNeverEntered) {
  const StageCounts all = counts_after(every_effect(), kSteps);
  EXPECT_GT(all.gravity_steps, 0);
  EXPECT_GT(all.side_wall_tests, 0);
  EXPECT_GT(all.cone_solves, 0);
  EXPECT_GT(all.stress_evaluations, 0);
  EXPECT_EQ(all.psd_evaluations, 1);
  EXPECT_EQ(all.network_evaluations, 1);

  SceneSpec no_gravity = every_effect();
  no_gravity.gravity = 0.0;
  const StageCounts weightless = counts_after(no_gravity, kSteps);
  EXPECT_EQ(weightless.gravity_steps, 0);
  EXPECT_GT(weightless.stress_evaluations, 0);  // the plate still comes down and presses

  SceneSpec no_wall = every_effect();
  no_wall.container.cylinder_radius = 0.0;
  const StageCounts open = counts_after(no_wall, kSteps);
  EXPECT_EQ(open.side_wall_tests, 0);
  EXPECT_GT(open.gravity_steps, 0);

  SceneSpec no_friction = every_effect();
  no_friction.material.grain_friction = 0.0;
  no_friction.material.wall_friction = 0.0;
  const StageCounts smooth = counts_after(no_friction, kSteps);
  EXPECT_EQ(smooth.cone_solves, 0);
  EXPECT_GT(smooth.stress_evaluations, 0);

  SceneSpec no_fracture = every_effect();
  no_fracture.fracture.reset();
  const StageCounts whole = counts_after(no_fracture, kSteps);
  EXPECT_EQ(whole.stress_evaluations, 0);
  EXPECT_GT(whole.cone_solves, 0);

  SceneSpec no_outputs = every_effect();
  no_outputs.outputs.psd_loads.clear();
  no_outputs.outputs.network_loads.clear();
  const StageCounts quiet = counts_after(no_outputs, kSteps);
  EXPECT_EQ(quiet.psd_evaluations, 0);
  EXPECT_EQ(quiet.network_evaluations, 0);
  EXPECT_GT(quiet.stress_evaluations, 0);
}

// A grain in free fall gains g h of speed a step, g the scene's gravity; without gravity it
// stays at rest. Ten steps after creation, before it can reach the bottom plate.
double fall_speed_after_ten_steps(double gravity) {
  SceneSpec scene = quick_single_grain();
  scene.gravity = gravity;
  scene.preparation.deposit = true;  // starts on its lattice site, above the bottom plate
  Result<std::unique_ptr<Simulation>> sim = Simulation::create(scene);
  EXPECT_TRUE(sim.ok()) << (sim.ok() ? "" : sim.error().message);
  if (!sim.ok())
    return NAN;
  for (int i = 0; i < 10; ++i)
    EXPECT_TRUE((*sim)->advance().ok());
  EXPECT_EQ((*sim)->last_report().contact_count, 0) << "the grain reached the bottom plate";
  return -(*sim)->world().bodies()[0].velocity.z() * units::kVelocity;
}

TEST(StagePlan, GravityIsTheScenesAndThePapersByDefault) {
  EXPECT_EQ(SceneSpec{}.gravity, 9.8);  // the paper's table: g = 9.8 m/s^2, its unit 1
  const double t = 10 * quick_single_grain().solver.time_step;
  EXPECT_NEAR(fall_speed_after_ten_steps(9.8), 9.8 * t, 1e-12);
  EXPECT_NEAR(fall_speed_after_ten_steps(1.62), 1.62 * t, 1e-12);  // the Moon
  EXPECT_EQ(fall_speed_after_ten_steps(0.0), 0.0);
}

TEST(StagePlan, GravityOutsideItsRangeIsRefusedNamingTheField) {
  for (double gravity : {-9.8, 100.5, static_cast<double>(NAN)}) {
    SceneSpec scene = quick_single_grain();
    scene.gravity = gravity;
    Status status = validate(scene);
    ASSERT_FALSE(status.ok()) << gravity;
    EXPECT_EQ(status.error().message.rfind("gravity: must be in [0, 100], got ", 0), 0u)
        << status.error().message;
  }
}

}  // namespace
}  // namespace crush::scene
