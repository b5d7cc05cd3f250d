// Every run ends and no scene can exhaust the machine (issue 11): resource budgets refused at
// validation, degenerate values refused with their ranges, policy limits and physical ends
// that stop every run, and a build that a stop request ends within a second.
#include <atomic>
#include <chrono>
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "crush/scene_io/scene_file.h"
#include "crush/scene/simulation.h"
#include "crush/scene/units.h"

namespace crush::scene {
namespace {

using Clock = std::chrono::steady_clock;

SceneSpec quick_single_grain() {
  Result<SceneSpec> scene =
      load_scene_file(std::string(CRUSH_SOURCE_DIR) + "/scenes/quick/single_grain.json");
  EXPECT_TRUE(scene.ok()) << (scene.ok() ? "" : scene.error().message);
  return scene.ok() ? *scene : SceneSpec{};
}

// The error validate() gives, or "" for a valid scene.
Error rejection(const SceneSpec& scene) {
  Status status = validate(scene);
  return status ? Error{ErrorCode::kInternal, ""} : status.error();
}

TEST(SceneBudgets, AMicronGrainInTheQuickCylinderIsRefusedNamingTheRadius) {
  // Issue 11, observed 1: in the documented range (0, 1], yet its placement lattice of ~1e10
  // cells per layer ended in std::bad_alloc and took the server down.
  SceneSpec scene = quick_single_grain();
  scene.grains.radius = 1e-6;
  const Error error = rejection(scene);
  EXPECT_EQ(error.code, ErrorCode::kResourceExhausted);
  EXPECT_NE(error.message.find("grains.radius"), std::string::npos) << error.message;
  EXPECT_NE(error.message.find("at least"), std::string::npos) << error.message;
  EXPECT_FALSE(Simulation::create(scene).ok());
}

TEST(SceneBudgets, ADenormalRadiusIsRefusedInsteadOfLoopingForever) {
  // Issue 11, observed 2: x += 5e-324 never advanced the lattice.
  for (const double cylinder : {0.125, 0.0}) {
    SceneSpec scene = quick_single_grain();
    scene.grains.radius = 5e-324;
    scene.container.cylinder_radius = cylinder;
    const Error error = rejection(scene);
    EXPECT_NE(error.message.find("grains.radius: must be in [1e-06, 1]"), std::string::npos)
        << error.message;
    EXPECT_FALSE(Simulation::create(scene).ok());
  }
}

TEST(SceneBudgets, TheSmallestRadiusTheMessageNamesIsAccepted) {
  SceneSpec scene = quick_single_grain();
  scene.fracture->min_diameter = 0.0;
  scene.outputs.psd_heights.clear();
  scene.grains.radius = 1e-6;
  const std::string message = rejection(scene).message;
  const std::size_t at = message.find("at least ");
  ASSERT_NE(at, std::string::npos) << message;
  const double smallest = std::stod(message.substr(at + 9));
  scene.grains.radius = smallest * 1.001;
  EXPECT_TRUE(validate(scene)) << rejection(scene).message;
  EXPECT_LE(placement_cells_per_layer(scene), static_cast<double>(budget::kMaxPlacementCells));
  scene.grains.radius = smallest * 0.99;
  EXPECT_EQ(rejection(scene).code, ErrorCode::kResourceExhausted);
}

TEST(SceneBudgets, GrainCountTimesVertexCountIsBudgeted) {
  // Issue 11, observed 2: count 100000 x vertexCount 1000 built for minutes, uncancellable.
  SceneSpec scene = quick_single_grain();
  scene.container.cylinder_radius = 0.0;
  scene.grains.count = 100000;
  scene.grains.vertex_count = 1000;
  const Error error = rejection(scene);
  EXPECT_EQ(error.code, ErrorCode::kResourceExhausted);
  EXPECT_NE(error.message.find("grains.count x grains.vertex_count"), std::string::npos);
  scene.grains.vertex_count = 20;  // 2e6 vertices: the budget exactly
  EXPECT_TRUE(validate(scene)) << rejection(scene).message;
}

TEST(SceneValidation, AStrengthThatUnderflowsInEngineUnitsIsRefusedNotAsserted) {
  // Found by the fuzzer: 5e-324 Pa is in (0, 1e10] but 0 in engine units, and the fracture
  // stage asserted on it (issue 11, observed 2: tensileStrength = 5e-324).
  SceneSpec scene = quick_single_grain();
  scene.fracture->tensile_strength = 5e-324;
  EXPECT_NE(rejection(scene).message.find("fracture.tensile_strength"), std::string::npos)
      << rejection(scene).message;
  EXPECT_FALSE(Simulation::create(scene).ok());
}

TEST(SceneValidation, DegenerateRatesAndStepsAreRefusedWithTheirRanges) {
  // Issue 11, observed 3: accepted, and they never ended.
  SceneSpec scene = quick_single_grain();
  scene.loading.rate = 5e-324;
  EXPECT_NE(rejection(scene).message.find("loading.displacement_rate: must be in [1e-09, 10]"),
            std::string::npos)
      << rejection(scene).message;
  scene = quick_single_grain();
  scene.loading.mode = LoadMode::kForce;
  scene.loading.rate = 5e-324;
  EXPECT_NE(rejection(scene).message.find("loading.force_rate: must be in [1e-06, 1e+09]"),
            std::string::npos)
      << rejection(scene).message;
  scene = quick_single_grain();
  scene.solver.time_step = 1e-300;
  EXPECT_NE(rejection(scene).message.find("solver.time_step: must be in [1e-08, 0.01]"),
            std::string::npos)
      << rejection(scene).message;
}

TEST(SceneValidation, ThePreparationProtocolHasTheSolversRanges) {
  SceneSpec scene = quick_single_grain();
  scene.preparation.time_step = 0.5;
  EXPECT_NE(rejection(scene).message.find("preparation.time_step: must be in [1e-08, 0.01]"),
            std::string::npos)
      << rejection(scene).message;
  scene = quick_single_grain();
  scene.preparation.tolerance = 0.5;
  EXPECT_NE(rejection(scene).message.find("preparation.tolerance: must be in [1e-12, 0.1]"),
            std::string::npos)
      << rejection(scene).message;
  scene = quick_single_grain();
  scene.preparation.max_sweeps = 0;
  EXPECT_NE(rejection(scene).message.find("preparation.max_sweeps: must be in [1, 100000]"),
            std::string::npos)
      << rejection(scene).message;
  scene = quick_single_grain();
  scene.preparation.time_step = 2e-4;
  scene.preparation.tolerance = 1e-3;
  scene.preparation.max_sweeps = 50;
  EXPECT_TRUE(validate(scene).ok());
}

TEST(SceneValidation, TheDocumentedCrossFieldRangesAreEnforced) {
  // Issue 11, observed 7.
  SceneSpec scene = quick_single_grain();
  scene.fracture->min_diameter = 2.0 * scene.grains.radius;
  EXPECT_NE(rejection(scene).message.find("fracture.min_diameter"), std::string::npos);
  scene = quick_single_grain();
  scene.container.plate_height = 0.03;
  scene.loading.stop.strain.reset();
  scene.loading.stop.height = 0.01;
  scene.outputs.psd_heights = {0.02, 0.035};
  EXPECT_NE(rejection(scene).message.find("outputs.psd_heights[1]: must be below"),
            std::string::npos)
      << rejection(scene).message;
  scene.outputs.psd_heights = {0.02};
  scene.loading.stop.height = 0.03;
  EXPECT_NE(rejection(scene).message.find("loading.stop.height: must be below"), std::string::npos);
}

TEST(SceneValidation, AStopHeightAboveTheInitialPlateEndsTheRunWithAnErrorNamingIt) {
  // Issue 11, observed 7: without container.plate_height the initial height is known only
  // after preparation; a stop.height above it ended the run at once as if it had been reached.
  SceneSpec scene = quick_single_grain();
  scene.loading.stop.height = 0.5;  // m: the bed is a 5 cm grain
  Result<std::unique_ptr<Simulation>> sim = Simulation::create(scene);
  ASSERT_TRUE(sim.ok()) << sim.error().message;
  Result<RunSummary> summary = (*sim)->run();
  ASSERT_FALSE(summary.ok());
  EXPECT_NE(summary.error().message.find("loading.stop.height: must be below the initial plate"),
            std::string::npos)
      << summary.error().message;
}

TEST(SceneValidation, DegenerateExplicitGrainsAreRefusedByValidationNotFirstByTheRun) {
  // Issue 11, observed 7: the service accepted these (it only validated), `crushd run`
  // refused them (it built the scene).
  SceneSpec scene = quick_single_grain();
  scene.fracture.reset();
  scene.outputs.psd_heights.clear();
  const std::vector<std::vector<double>> degenerate = {
      {0, 0, 0.01, 0.01, 0, 0.01, 0, 0.01, 0.01, 0.01, 0.01, 0.01},  // coplanar
      {0, 0, 0.01, 0, 0, 0.01, 0, 0, 0.01, 0, 0, 0.01},              // one point four times
      {0, 0, 0.01, 0.01, 0, 0.01, 0.02, 0, 0.01, 0.03, 0, 0.01},     // collinear
  };
  for (const auto& xyz : degenerate) {
    scene.grains.explicit_grains = {{0, 0, 0.01, 0.02, 0, 0.01, 0, 0.02, 0.01, 0, 0, 0.03}, xyz};
    const Error error = rejection(scene);
    EXPECT_NE(error.message.find("grains.explicit_grains[1]"), std::string::npos) << error.message;
  }
  scene.grains.explicit_grains = {{0, 0, 0.01, 0.02, 0, 0.01, 0, 0.02, 0.01, 0, 0, 0.03}};
  EXPECT_TRUE(validate(scene)) << rejection(scene).message;
}

TEST(RunLimits, EveryRunHasDefaultLimitsThatAsceneMayRaiseButNotRemove) {
  const SceneSpec defaults;
  EXPECT_EQ(defaults.loading.stop.max_steps, 10'000'000);
  EXPECT_EQ(defaults.loading.stop.max_simulated_time, 1000.0);
  SceneSpec scene = quick_single_grain();
  scene.loading.stop.max_steps = 0;
  EXPECT_NE(rejection(scene).message.find("loading.stop.max_steps"), std::string::npos);
  scene.loading.stop.max_steps = 2'000'000'000;
  EXPECT_NE(rejection(scene).message.find("loading.stop.max_steps"), std::string::npos);
  scene.loading.stop.max_steps = 1'000'000'000;
  scene.loading.stop.max_simulated_time = INFINITY;
  EXPECT_NE(rejection(scene).message.find("loading.stop.max_simulated_time"), std::string::npos);
  scene.loading.stop.max_simulated_time = 1e5;
  EXPECT_TRUE(validate(scene));
}

TEST(RunLimits, MaxStepsEndsARunWhoseConditionsAreNeverMet) {
  SceneSpec scene = quick_single_grain();
  scene.loading.stop.max_steps = 120;  // preparation (0.2 s = 4000 steps) never ends first
  Result<std::unique_ptr<Simulation>> sim = Simulation::create(scene);
  ASSERT_TRUE(sim.ok()) << sim.error().message;
  Result<RunSummary> summary = (*sim)->run();
  ASSERT_TRUE(summary.ok()) << summary.error().message;
  EXPECT_EQ(summary->stop_reason, "max_steps");
  EXPECT_EQ(summary->final_state.step, 120);
  EXPECT_EQ(summary->final_state.plate_height, 0.0);  // never loaded: no plate
  EXPECT_TRUE((*sim)->psd_snapshots().empty());
}

TEST(RunLimits, MaxSimulatedTimeEndsTheRun) {
  SceneSpec scene = quick_single_grain();
  scene.loading.stop.max_simulated_time = 0.25;  // 0.2 s of preparation, then 0.05 s loading
  Result<std::unique_ptr<Simulation>> sim = Simulation::create(scene);
  ASSERT_TRUE(sim.ok()) << sim.error().message;
  Result<RunSummary> summary = (*sim)->run();
  ASSERT_TRUE(summary.ok()) << summary.error().message;
  EXPECT_EQ(summary->stop_reason, "max_simulated_time");
  EXPECT_NEAR(summary->final_state.time, 0.25, 1e-4);
}

TEST(RunLimits, TheLastSeriesSampleCarriesTheStopReasonAndNoOtherDoes) {
  // Issue 11 deliver 1: every stop reason is reported in the series, the summary and the Job.
  for (const char* reason : {"max_steps", "max_simulated_time"}) {
    SceneSpec scene = quick_single_grain();
    if (std::string(reason) == "max_steps")
      scene.loading.stop.max_steps = 4300;  // into the loading (preparation: 4000 steps)
    else
      scene.loading.stop.max_simulated_time = 0.22;
    Result<std::unique_ptr<Simulation>> sim = Simulation::create(scene);
    ASSERT_TRUE(sim.ok()) << sim.error().message;
    Result<RunSummary> summary = (*sim)->run();
    ASSERT_TRUE(summary.ok()) << summary.error().message;
    EXPECT_EQ(summary->stop_reason, reason);
    EXPECT_EQ(summary->final_state.stop_reason, reason);
    const std::vector<Progress>& series = (*sim)->series();
    ASSERT_GE(series.size(), 2u);
    EXPECT_EQ(series.back().phase, Phase::kDone);
    EXPECT_EQ(series.back().stop_reason, reason);
    for (std::size_t i = 0; i + 1 < series.size(); ++i)
      EXPECT_EQ(series[i].stop_reason, "") << reason << ", sample " << i;
  }
}

TEST(RunLimits, ADrivenPlateRestsOnAnUnbreakableGrainUntilTheLoadStop) {
  // Issue 11, observed 3: displacement control, no fracture, stop.load 1e9: the kinematic plate
  // passed through the grain and the bottom plate and went on. The plate is now driven through
  // the machine's spring (docs/contact_dynamics.md): it rests on the grain, and the force grows
  // at k v until the load stop.
  SceneSpec scene = quick_single_grain();
  scene.fracture.reset();
  scene.outputs.psd_heights.clear();
  scene.preparation.max_time = 0.005;
  scene.loading.rate = 2.0;  // m/s: 2e8 N/s against the grain with the default 1e8 N/m
  scene.loading.stop = StopSpec{};
  scene.loading.stop.load = 1e6;
  scene.loading.stop.max_steps = 20000;
  Result<std::unique_ptr<Simulation>> sim = Simulation::create(scene);
  ASSERT_TRUE(sim.ok()) << sim.error().message;
  Result<RunSummary> summary = (*sim)->run();
  ASSERT_TRUE(summary.ok()) << summary.error().message;
  EXPECT_EQ(summary->stop_reason, "load");
  // Resting on the grain, not through it: the grain's top is under the plate, within the one
  // step of travel a rigid contact may penetrate on impact (stability_test.cpp) plus the drift
  // the solver's tolerance allows under the load since (measured: 1.06 steps of travel).
  const double grain_top = (*sim)->world().highest_grain_point() * units::kLength;
  EXPECT_GT(summary->final_state.plate_height, 0.5 * grain_top);
  EXPECT_LT(grain_top,
            summary->final_state.plate_height + 2.0 * scene.loading.rate * scene.solver.time_step);
  EXPECT_GE(summary->final_state.plate_force, 1e6);
  EXPECT_EQ((*sim)->series().back().phase, Phase::kDone);
}

TEST(RunLimits, AForcePlateWithNothingLeftBetweenThePlatesEndsTheRun) {
  // Issue 11, observed 3: every fragment left (generation limit), and the force-driven plate
  // fell for ever (u_z 4.5e13 cm at t = 88 s).
  SceneSpec scene = quick_single_grain();
  scene.outputs.psd_heights.clear();
  scene.fracture->generation_limit = 0;  // the first split's children leave
  scene.preparation.max_time = 0.005;
  scene.loading.mode = LoadMode::kForce;
  scene.loading.rate = 2e6;  // N/s: breaks near 20 kN after ~200 steps
  scene.loading.plate_mass = 0.05;
  scene.loading.stop = StopSpec{};
  scene.loading.stop.load = 8e4;
  scene.loading.stop.max_steps = 20000;
  Result<std::unique_ptr<Simulation>> sim = Simulation::create(scene);
  ASSERT_TRUE(sim.ok()) << sim.error().message;
  Result<RunSummary> summary = (*sim)->run();
  ASSERT_TRUE(summary.ok()) << summary.error().message;
  EXPECT_EQ(summary->stop_reason, "no_grains");
  EXPECT_EQ(summary->final_state.fragments, 0);
  EXPECT_LT(summary->final_state.step, 20000);
}

TEST(SimulationBuild, AStopRequestEndsALargeBuildWithinASecond) {
  // Issue 11, observed 2: cancellation was checked only between steps, never while building.
  SceneSpec scene = quick_single_grain();
  scene.container.cylinder_radius = 0.0;
  scene.fracture.reset();
  scene.outputs.psd_heights.clear();
  scene.grains.count = 100000;  // 2e6 vertices, the budget: seconds of hulls
  const Clock::time_point start = Clock::now();
  const auto stop_after = std::chrono::milliseconds(200);
  std::atomic<long> asked{0};
  Result<std::unique_ptr<Simulation>> sim = Simulation::create(scene, [&] {
    ++asked;
    return Clock::now() - start > stop_after;
  });
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  ASSERT_FALSE(sim.ok());
  EXPECT_EQ(sim.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_NE(sim.error().message.find("cancelled"), std::string::npos);
  EXPECT_LT(seconds, 1.2);
  EXPECT_GT(asked.load(), 1);
}

TEST(SimulationBuild, PlacementIsUnchangedForTheShippedScenes) {
  // The lattice now stops at the sites it needs; the grains it places are the same.
  SceneSpec scene = quick_single_grain();
  Result<std::unique_ptr<Simulation>> a = Simulation::create(scene);
  ASSERT_TRUE(a.ok());
  const Eigen::Vector3d position = (*a)->world().bodies()[0].position;
  // The first lattice site inside the quick cylinder (R = 0.125 m, a = 0.025 m), engine units.
  const double spacing = 2.3 * 1.0, extent = 5.0;
  bool found = false;
  for (double x = -extent; x <= extent && !found; x += spacing) {
    for (double y = -extent; y <= extent && !found; y += spacing) {
      if (std::hypot(x, y) + 1.2 < extent) {
        EXPECT_DOUBLE_EQ(position.x(), x);
        EXPECT_DOUBLE_EQ(position.y(), y);
        found = true;
      }
    }
  }
  EXPECT_TRUE(found);
}

// Issue 11, deliver 3: resident memory has a budget of its own. The estimate counts at least
// the grains' vertices, and a run that outgrows loading.stop.max_memory fails naming it
// (RESOURCE_EXHAUSTED: the job fails, the server goes on) at the first memory check.
TEST(RunLimits, ARunOverItsMemoryBudgetFailsNamingTheBudget) {
  SceneSpec scene = quick_single_grain();
  scene.grains.count = 200;
  scene.grains.vertex_count = 200;
  scene.preparation.deposit = true;
  scene.fracture.reset();
  const auto run_64_steps = [](const SceneSpec& s) -> Status {
    Result<std::unique_ptr<Simulation>> sim = Simulation::create(s);
    if (!sim)
      return sim.error();
    std::int64_t vertex_bytes = 0;
    for (const dynamics::Body& body : (*sim)->world().bodies())
      vertex_bytes += static_cast<std::int64_t>(body.shape->polyhedron.vertices().size() * 24);
    EXPECT_GT((*sim)->estimated_bytes(), 2 * vertex_bytes);  // the shapes and their posed copies
    for (int step = 0; step < 64; ++step) {
      if (Result<Phase> phase = (*sim)->advance(); !phase)
        return phase.error();
    }
    return Status::Ok();
  };
  EXPECT_TRUE(run_64_steps(scene).ok());  // the default budget, 4e9 bytes
  scene.loading.stop.max_memory = 1e6;
  Status over = run_64_steps(scene);
  ASSERT_FALSE(over.ok());
  EXPECT_EQ(over.error().code, ErrorCode::kResourceExhausted);
  EXPECT_EQ(over.error().message.rfind("loading.stop.max_memory: the run's structures hold about ", 0),
            0u)
      << over.error().message;
  scene.loading.stop.max_memory = 1e5;  // below its range
  Status refused = validate(scene);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.error().message, "loading.stop.max_memory: must be in [1e+06, 6.4e+10], got 100000");
}

}  // namespace
}  // namespace crush::scene
