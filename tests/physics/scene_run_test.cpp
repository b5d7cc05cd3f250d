// The quick scenes end to end through the run loop, and the run loop's own guarantees.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <numeric>
#include <string>

#include <gtest/gtest.h>

#include "crush/analysis/analysis.h"
#include "crush/scene/run_report.h"
#include "crush/scene_io/scene_file.h"
#include "crush/scene/simulation.h"
#include "crush/scene/units.h"

namespace crush::scene {
namespace {

SceneSpec quick(const char* name) {
  Result<SceneSpec> scene =
      load_scene_file(std::string(CRUSH_SOURCE_DIR) + "/scenes/quick/" + name + ".json");
  EXPECT_TRUE(scene.ok()) << (scene.ok() ? "" : scene.error().message);
  return scene.ok() ? *scene : SceneSpec{};
}

std::unique_ptr<Simulation> make(const SceneSpec& scene) {
  Result<std::unique_ptr<Simulation>> simulation = Simulation::create(scene);
  EXPECT_TRUE(simulation.ok()) << (simulation.ok() ? "" : simulation.error().message);
  return simulation.ok() ? std::move(simulation).value() : nullptr;
}

std::vector<analysis::SizeSample> sample_of(const PsdSnapshot& psd) {
  std::vector<analysis::SizeSample> sample;
  for (std::size_t i = 0; i < psd.diameters.size(); ++i) {
    sample.push_back({psd.diameters[i], psd.volumes[i]});
  }
  return sample;
}

TEST(QuickScenes, SingleGrainLoadsBreaksProgressivelyAndConservesVolume) {
  auto sim = make(quick("single_grain"));
  ASSERT_TRUE(sim);
  const double initial_volume = sim->world().bodies()[0].shape->volume * std::pow(0.025, 3);
  Result<RunSummary> summary = sim->run();
  ASSERT_TRUE(summary.ok()) << summary.error().message;
  EXPECT_EQ(summary->stop_reason, "strain");
  // The force rose to breaking loads, and fragments kept appearing as the plate descended.
  double peak_force = 0.0;
  std::vector<int> ever_in_loading;
  for (const Progress& p : sim->series()) {
    peak_force = std::max(peak_force, p.plate_force_peak);
    if (p.phase != Phase::kPreparation)
      ever_in_loading.push_back(p.fragments_ever);
    EXPECT_TRUE(std::isnan(p.applied_load)) << "displacement control applies no load";
  }
  EXPECT_GT(peak_force, 5000.0);  // N: a 5 cm grain of 20 MPa breaks near 20 kN
  ASSERT_GT(ever_in_loading.size(), 10u);
  const int middle = ever_in_loading[ever_in_loading.size() / 2];
  EXPECT_GT(middle, 1);
  EXPECT_GT(ever_in_loading.back(), middle);
  // Every PSD snapshot: CVF runs monotonically from above 0 to exactly 1, and the pieces (in
  // the simulation or removed) add up to the grain.
  ASSERT_EQ(sim->psd_snapshots().size(), 3u);
  for (const PsdSnapshot& psd : sim->psd_snapshots()) {
    const auto sample = sample_of(psd);
    Result<analysis::CumulativeVolumeFraction> cvf = analysis::cumulative_volume_fraction(sample);
    ASSERT_TRUE(cvf.ok());
    EXPECT_GT(cvf->fraction.front(), 0.0);
    EXPECT_EQ(cvf->fraction.back(), 1.0);
    for (std::size_t i = 1; i < cvf->fraction.size(); ++i) {
      EXPECT_GE(cvf->fraction[i], cvf->fraction[i - 1]);
    }
    const double volume = std::accumulate(psd.volumes.begin(), psd.volumes.end(), 0.0);
    EXPECT_NEAR(volume / initial_volume, 1.0, 1e-9);
  }
  // Its first snapshot (0.034 m) is the intact grain just after the plate met it, below the
  // initial plate (0.0342 m): no "taken when loading started" warning.
  EXPECT_EQ(sim->psd_snapshots()[0].at.fragments, 1);
  for (const std::string& warning : run_warnings(sim->spec(), *sim))
    EXPECT_EQ(warning.find("outputs.psd_heights"), std::string::npos) << warning;
}

TEST(RunWarnings, APsdHeightAboveTheInitialPlateIsTakenWhenLoadingStartsAndSaidSo) {
  // Issue 11, observed 7: outputs.psd_heights above the initial plate were taken at once and
  // not said. That height is known only when loading starts and differs between the
  // realizations of a study, so the snapshot is kept and the Job warns.
  SceneSpec scene = quick("single_grain");
  scene.outputs.psd_heights = {0.05, 0.03};
  scene.loading.stop.strain = 0.15;  // past 0.03 m from 0.0342 m
  auto sim = make(scene);
  ASSERT_TRUE(sim);
  ASSERT_TRUE(sim->run().ok());
  ASSERT_EQ(sim->psd_snapshots().size(), 2u);
  const PsdSnapshot& early = sim->psd_snapshots()[0];
  EXPECT_EQ(early.target, 0.05);
  EXPECT_LT(early.at.plate_height, 0.05);
  EXPECT_LT(early.at.plate_displacement, 1e-6) << "taken when loading started";
  const std::vector<std::string> warnings = run_warnings(sim->spec(), *sim);
  const auto about = [&](const std::string& part) {
    return std::count_if(warnings.begin(), warnings.end(), [&](const std::string& w) {
      return w.find(part) != std::string::npos;
    });
  };
  EXPECT_EQ(about("outputs.psd_heights 0.05 m: not below the initial plate height 0.034"), 1)
      << (warnings.empty() ? "no warnings" : warnings.front());
  EXPECT_EQ(about("outputs.psd_heights 0.03 m"), 0);
}

TEST(QuickScenes, PackedBedSettlesCompactsThenBreaksWithAFinitePowerLaw) {
  auto sim = make(quick("packed_bed"));
  ASSERT_TRUE(sim);
  Result<RunSummary> summary = sim->run();
  ASSERT_TRUE(summary.ok()) << summary.error().message;
  EXPECT_EQ(sim->preparation_end(), "relaxed");
  EXPECT_EQ(summary->stop_reason, "load");
  // The bed compacted (the plate moved down) before the first break.
  const auto table = sim->fragment_table();
  const auto first_child =
      std::find_if(table.begin(), table.end(), [](const auto& r) { return r.parent != 0; });
  ASSERT_NE(first_child, table.end()) << "nothing broke";
  EXPECT_GT(first_child->birth.plate_displacement, 0.0);
  EXPECT_GT(first_child->birth.plate_load, 0.0);
  // A fragment's birth load is the run's load, the applied F(t) of the ramp, not the plate's
  // contact force: the first split comes as the plate lands, at a contact force of 14 kN where
  // F(t) is 1.1 kN. Every loading step takes h, so F(t) at a step follows from the last sample.
  const Progress last = sim->series().back();
  const double rate = quick("packed_bed").loading.rate, h = quick("packed_bed").solver.time_step;
  ASSERT_FALSE(std::isnan(last.applied_load));
  for (const auto& record : table) {
    if (record.parent == 0)
      continue;
    const double applied =
        last.applied_load - rate * h * static_cast<double>(last.step - record.birth.step);
    EXPECT_NEAR(record.birth.plate_load, applied, 1e-6 * applied) << "fragment " << record.id;
  }
  // Power-law tail of the final PSD above 0.2 d_max.
  ASSERT_FALSE(sim->psd_snapshots().empty());
  Result<std::vector<double>> x =
      analysis::normalised_diameters(sample_of(sim->psd_snapshots().back()));
  ASSERT_TRUE(x.ok());
  Result<analysis::PowerLawFit> tail = analysis::fit_power_law_tail(*x, 0.2);
  ASSERT_TRUE(tail.ok()) << tail.error().message;
  EXPECT_TRUE(std::isfinite(tail->alpha));
  EXPECT_GT(tail->alpha, 1.0);
}

// Issue 10 item 2: the inertial number says whether a run is quasi-static (docs/validation.md).
TEST(InertialNumber, ScalesLinearlyWithThePlateSpeedAtTheSameStateAndVanishesAtRest) {
  // The paper's single grain: v = 2.5e-4 m/s, h = d = 5 cm, rho_s = 2500 kg/m^3, R = 12.5 cm,
  // F = 1 kN: P = 1000 / (pi 0.125^2) = 20 372 Pa, eps_dot = 5e-3 1/s,
  // I = 5e-3 * 0.05 * sqrt(2500 / 20 372) = 8.758e-5, quasi-static by a factor 11.
  const double paper = inertial_number(2.5e-4, 0.05, 1000.0, 0.05, 2500.0, 0.125);
  EXPECT_NEAR(paper, 8.7578e-5, 1e-8);
  EXPECT_DOUBLE_EQ(inertial_number(5e-4, 0.05, 1000.0, 0.05, 2500.0, 0.125), 2.0 * paper);
  EXPECT_DOUBLE_EQ(inertial_number(1e-2, 0.05, 1000.0, 0.05, 2500.0, 0.125), 40.0 * paper);
  EXPECT_EQ(inertial_number(0.0, 0.05, 1000.0, 0.05, 2500.0, 0.125), 0.0) << "a plate at rest";
  EXPECT_DOUBLE_EQ(inertial_number(2.5e-4, 0.05, 4000.0, 0.05, 2500.0, 0.125), 0.5 * paper)
      << "I goes as 1 / sqrt(P)";
  EXPECT_DOUBLE_EQ(inertial_number(2.5e-4, 0.025, 1000.0, 0.05, 2500.0, 0.125), 2.0 * paper)
      << "the same speed over half the height is twice the strain rate";
  // Undefined, never a division by zero: no force (or a pull), no height, no side wall, no
  // grains, a NaN.
  for (double value : {inertial_number(2.5e-4, 0.05, 0.0, 0.05, 2500.0, 0.125),
                       inertial_number(2.5e-4, 0.05, -5.0, 0.05, 2500.0, 0.125),
                       inertial_number(2.5e-4, 0.0, 1000.0, 0.05, 2500.0, 0.125),
                       inertial_number(2.5e-4, 0.05, 1000.0, 0.05, 2500.0, 0.0),
                       inertial_number(2.5e-4, 0.05, 1000.0, 0.0, 2500.0, 0.125),
                       inertial_number(NAN, 0.05, 1000.0, 0.05, 2500.0, 0.125),
                       inertial_number(2.5e-4, 0.05, NAN, 0.05, 2500.0, 0.125)})
    EXPECT_TRUE(std::isnan(value)) << value;
}

TEST(InertialNumber, IsAbsentBeforeLoadingAndVanishesWhenAForcePlateComesToRestOnTheGrain) {
  // A force-controlled plate on an unbreakable grain: it falls, meets the grain and rests on
  // it while the load ramps; a rigid grain on a fixed bottom plate leaves it no speed.
  SceneSpec scene = quick("single_grain");
  scene.fracture.reset();
  scene.outputs.psd_heights.clear();
  scene.outputs.series_interval = 0.001;
  scene.preparation.max_time = 0.005;
  scene.loading.mode = LoadMode::kForce;
  scene.loading.rate = 1e5;  // N/s
  scene.loading.plate_mass = 0.05;
  scene.loading.stop = StopSpec{};
  scene.loading.stop.time = 0.1;
  auto sim = make(scene);
  ASSERT_TRUE(sim);
  ASSERT_TRUE(sim->run().ok());
  int undefined_under_load = 0;
  std::vector<double> pressed;
  for (const Progress& p : sim->series()) {
    if (p.phase == Phase::kPreparation) {
      EXPECT_TRUE(std::isnan(p.inertial_number)) << "no plate yet, step " << p.step;
    } else if (!(p.plate_force > 0.0)) {
      EXPECT_TRUE(std::isnan(p.inertial_number)) << "no force, step " << p.step;
      ++undefined_under_load;
    } else {
      EXPECT_TRUE(std::isfinite(p.inertial_number)) << "step " << p.step;
      EXPECT_GE(p.inertial_number, 0.0);
      pressed.push_back(p.inertial_number);
    }
  }
  ASSERT_GT(pressed.size(), 20u);
  // At rest on the grain for the last half of the loading: quasi-static by orders of magnitude.
  for (std::size_t i = pressed.size() / 2; i < pressed.size(); ++i)
    EXPECT_LT(pressed[i], 1e-6) << "sample " << i << " of the pressed ones";
}

// Under force control the load is the applied F(t). A plate started 1 cm above an unbreakable
// grain falls onto it and lands with a contact force of about m v / h, some 20 kN, where F(t)
// is 40 N; the run must neither stop there nor take its load snapshot there.
TEST(RunLoop, AForcePlateStopsAndSnapshotsAtTheAppliedLoadNotAtItsLandingSpike) {
  SceneSpec scene = quick("single_grain");
  scene.fracture.reset();
  scene.outputs.psd_heights.clear();
  scene.outputs.psd_loads = {300.0};
  scene.outputs.series_interval = scene.solver.time_step;  // every step
  scene.preparation.max_time = 0.005;
  scene.loading.mode = LoadMode::kForce;
  scene.loading.rate = 1000.0;  // N/s
  scene.loading.plate_mass = 1.0;
  scene.loading.stop = StopSpec{};
  scene.loading.stop.load = 500.0;
  auto probe = make(scene);
  ASSERT_TRUE(probe);
  scene.container.plate_height = probe->world().highest_grain_point() * units::kLength + 0.01;
  auto sim = make(scene);
  ASSERT_TRUE(sim);
  Result<RunSummary> summary = sim->run();
  ASSERT_TRUE(summary.ok()) << summary.error().message;
  EXPECT_EQ(summary->stop_reason, "load");
  double landing = 0.0, loading_start = NAN;
  for (const Progress& p : sim->series()) {
    if (p.phase != Phase::kPreparation && std::isnan(loading_start))
      loading_start = p.time - scene.solver.time_step;  // the sample after loading's first step
    landing = std::max(landing, p.plate_force_peak);
  }
  EXPECT_GT(landing, 2000.0);  // the spike that used to stop the run
  const double h = scene.solver.time_step;
  // Every sample records the applied F(t) of the ramp, which the plot and the stop read.
  for (const Progress& p : sim->series()) {
    if (p.phase == Phase::kPreparation) {
      EXPECT_TRUE(std::isnan(p.applied_load)) << "no ramp yet, step " << p.step;
      continue;
    }
    EXPECT_NEAR(p.applied_load, 1000.0 * (p.time - loading_start), 1000.0 * 2 * h) << p.step;
  }
  EXPECT_EQ(sim->series().back().applied_load, sim->current_load());
  EXPECT_NEAR(summary->final_state.time - loading_start, 0.5, 0.001 + 2 * h);
  ASSERT_EQ(sim->psd_snapshots().size(), 1u);
  EXPECT_NEAR(sim->psd_snapshots()[0].at.time - loading_start, 0.3, 0.001 + 2 * h);
  EXPECT_NEAR(sim->current_load(), 500.0, 1000.0 * h);
  // The stop is not reported as overshot: the applied load moved by one step's ramp.
  for (const std::string& warning : run_warnings(scene, *sim))
    EXPECT_EQ(warning.find("loading.stop.load"), std::string::npos) << warning;
}

// A network snapshot pairs the step's contacts with the bodies they name. Taken after the
// step's splits (as it was), a contact named a fragment's index that then belonged to another
// body, or to none: the paper bed's 78 kN snapshot named grain 785 of 785.
// Every contact of every snapshot must name two bodies in range that face each other across its
// normal: the centroid of B ahead of A's along n, and within the sum of their diameters.
TEST(RunLoop, EveryNetworkContactNamesTwoBodiesThatFaceEachOtherAcrossItsNormal) {
  // The quick bed's first splits come near 1.5 kN applied; a target every 3 N (the ramp's step)
  // from 0.5 to 3 kN takes a snapshot in every step of that stretch, the splitting ones too.
  SceneSpec scene = quick("packed_bed");
  scene.outputs.psd_loads.clear();
  scene.outputs.network_loads.clear();
  for (double load = 500.0; load <= 3000.0; load += 3.0)
    scene.outputs.network_loads.push_back(load);
  scene.loading.stop.load = 3000.0;
  scene.fracture->generation_limit = 1;  // a second split removes the piece: indices shift
  auto sim = make(scene);
  ASSERT_TRUE(sim);
  ASSERT_TRUE(sim->run().ok());
  int checked = 0;
  for (const NetworkSnapshot& network : sim->network_snapshots()) {
    const int bodies = static_cast<int>(network.diameters.size());
    ASSERT_EQ(network.positions.size(), 3u * network.diameters.size());
    for (const NetworkSnapshot::Contact& c : network.contacts) {
      ASSERT_GE(c.grain_a, 0);
      ASSERT_LT(c.grain_a, bodies) << "load " << network.target_load;
      ASSERT_LT(c.grain_b, bodies) << "load " << network.target_load;
      double along = 0.0, distance = 0.0;
      for (int k = 0; k < 3; ++k) {
        const double dx = network.positions[3 * c.grain_b + k] - network.positions[3 * c.grain_a + k];
        along += dx * c.normal[k];
        distance += dx * dx;
      }
      EXPECT_GT(along, -1e-3) << "load " << network.target_load;
      EXPECT_LT(std::sqrt(distance), network.diameters[c.grain_a] + network.diameters[c.grain_b]);
      ++checked;
    }
  }
  EXPECT_GT(checked, 1000);
  EXPECT_GT(sim->network_snapshots().back().diameters.size(), 20u);  // it broke in the stretch
}

TEST(RunLoop, RestoreAndContinueGivesTheSameStateAsAnUninterruptedRun) {
  const SceneSpec scene = quick("single_grain");
  auto uninterrupted = make(scene);
  auto interrupted = make(scene);
  ASSERT_TRUE(uninterrupted && interrupted);
  const int checkpoint_step = 16000, final_step = 30000;  // grains break after the checkpoint
  for (int step = 0; step < checkpoint_step; ++step)
    ASSERT_TRUE(interrupted->advance().ok());
  const std::size_t pieces_at_checkpoint = interrupted->world().bodies().size();
  const std::vector<std::uint8_t> bytes = interrupted->checkpoint();
  auto resumed = make(scene);
  ASSERT_TRUE(resumed);
  ASSERT_TRUE(resumed->restore(bytes).ok());
  EXPECT_EQ(resumed->state_hash(), interrupted->state_hash());
  for (int step = checkpoint_step; step < final_step; ++step) {
    ASSERT_TRUE(resumed->advance().ok());
    ASSERT_TRUE(interrupted->advance().ok());
  }
  for (int step = 0; step < final_step; ++step)
    ASSERT_TRUE(uninterrupted->advance().ok());
  EXPECT_GT(uninterrupted->world().bodies().size(), pieces_at_checkpoint);  // it broke after it
  EXPECT_EQ(resumed->state_hash(), uninterrupted->state_hash());
  EXPECT_EQ(interrupted->state_hash(), uninterrupted->state_hash());
  EXPECT_EQ(resumed->fragment_table().size(), uninterrupted->fragment_table().size());
  EXPECT_EQ(resumed->current().fracture_area, uninterrupted->current().fracture_area);
}

// A preparation protocol (preparation.time_step, .tolerance, .max_sweeps) steps the deposit
// its own way, the loading with the solver's settings, and a run checkpointed in either phase
// resumes bitwise (the warm starts are not rescaled twice).
TEST(RunLoop, APreparationProtocolDepositsWithItsOwnStepAndLoadsWithTheSolvers) {
  SceneSpec scene = quick("packed_bed");
  scene.preparation.time_step = 4.0 * scene.solver.time_step;
  scene.preparation.tolerance = 1e-3;
  scene.preparation.max_sweeps = 40;
  auto uninterrupted = make(scene);
  auto interrupted = make(scene);
  ASSERT_TRUE(uninterrupted && interrupted);
  int preparation_steps = 0;
  std::vector<std::uint8_t> in_preparation;
  while (interrupted->phase() == Phase::kPreparation) {
    ASSERT_TRUE(interrupted->advance().ok());
    ++preparation_steps;
    ASSERT_LE(interrupted->last_report().solver.sweeps, 40);
    if (preparation_steps == 500)
      in_preparation = interrupted->checkpoint();
    ASSERT_LT(preparation_steps, 20000) << "the deposit never relaxed";
  }
  ASSERT_FALSE(in_preparation.empty());
  EXPECT_EQ(interrupted->preparation_end(), "relaxed");
  // Every preparation step took the protocol's step.
  const double prepared = interrupted->world().time() * units::kTime;
  EXPECT_NEAR(prepared, preparation_steps * *scene.preparation.time_step, 1e-9);
  // Loading takes the solver's step.
  for (int step = 0; step < 200; ++step)
    ASSERT_TRUE(interrupted->advance().ok());
  EXPECT_NEAR(interrupted->world().time() * units::kTime - prepared, 200 * scene.solver.time_step,
              1e-9);
  const std::vector<std::uint8_t> in_loading = interrupted->checkpoint();
  const std::int64_t loading_step = interrupted->world().step_count();

  auto from_preparation = make(scene);
  auto from_loading = make(scene);
  ASSERT_TRUE(from_preparation && from_loading);
  ASSERT_TRUE(from_preparation->restore(in_preparation).ok());
  ASSERT_TRUE(from_loading->restore(in_loading).ok());
  const std::int64_t final_step = loading_step + 300;
  for (auto* sim : {uninterrupted.get(), from_preparation.get()}) {
    while (sim->world().step_count() < loading_step)
      ASSERT_TRUE(sim->advance().ok());
  }
  EXPECT_EQ(uninterrupted->state_hash(), interrupted->state_hash());
  EXPECT_EQ(from_preparation->state_hash(), interrupted->state_hash());
  for (auto* sim : {uninterrupted.get(), from_preparation.get(), from_loading.get(),
                    interrupted.get()}) {
    while (sim->world().step_count() < final_step)
      ASSERT_TRUE(sim->advance().ok());
  }
  EXPECT_EQ(from_loading->state_hash(), uninterrupted->state_hash());
  EXPECT_EQ(from_preparation->state_hash(), uninterrupted->state_hash());
  EXPECT_EQ(interrupted->state_hash(), uninterrupted->state_hash());
}

// A job interrupted under checkpoint version 2 (crushd before schema 4) resumes under this
// build. tests/data/single_grain_checkpoint_v2.bin was written by that code at step 16000 of
// the scene beside it (the program that wrote it: the commit that added it).
// Until 2026-12-17 this also compared the resumed run with an uninterrupted run of this build.
// That holds only while the physics is the one that wrote the file; the plate contact's
// tie-breaking (collision/point_reduction.h) changed it. The restored state is checked for
// completeness on the current layout, which shares the world and fracture layouts with version
// 2 (RunLoop.RestoreAndContinueGivesTheSameStateAsAnUninterruptedRun); here, that every field
// of version 2 is read where it belongs and that the run resumes from it deterministically.
TEST(RunLoop, AVersionTwoCheckpointStillResumesWithEveryFieldItHeld) {
  const std::string data = std::string(CRUSH_SOURCE_DIR) + "/tests/data/";
  Result<SceneSpec> scene = load_scene_file(data + "single_grain_checkpoint_v2.json");
  ASSERT_TRUE(scene.ok()) << scene.error().message;
  std::ifstream file(data + "single_grain_checkpoint_v2.bin", std::ios::binary);
  const std::vector<std::uint8_t> bytes{std::istreambuf_iterator<char>(file),
                                        std::istreambuf_iterator<char>()};
  ASSERT_EQ(bytes.size(), 12323u);
  auto resumed = make(*scene);
  auto twin = make(*scene);
  ASSERT_TRUE(resumed && twin);
  ASSERT_TRUE(resumed->restore(bytes).ok());
  ASSERT_TRUE(twin->restore(bytes).ok());
  EXPECT_EQ(resumed->current().step, 16000);
  EXPECT_EQ(resumed->world().step_count(), 16000);
  EXPECT_EQ(resumed->phase(), Phase::kLoading);
  ASSERT_FALSE(resumed->series().empty());
  for (const Progress& p : resumed->series()) {  // version 2 recorded neither
    EXPECT_TRUE(std::isnan(p.inertial_number));
    EXPECT_EQ(p.stop_reason, "");
  }
  // The series ends within one series interval before the world's clock, and goes on from it.
  const Progress last = resumed->series().back();
  const std::size_t restored_samples = resumed->series().size();
  const double interval = scene->outputs.series_interval.value_or(1000 * scene->solver.time_step);
  EXPECT_LE(last.step, 16000);
  EXPECT_GE(last.step, 16000 - std::llround(interval / scene->solver.time_step));
  EXPECT_LE(static_cast<std::size_t>(last.fragments), resumed->world().bodies().size());
  for (int step = 16000; step < 32000; ++step) {
    ASSERT_TRUE(resumed->advance().ok());
    ASSERT_TRUE(twin->advance().ok());
  }
  EXPECT_EQ(resumed->state_hash(), twin->state_hash());
  EXPECT_GT(resumed->series().size(), restored_samples);
  EXPECT_GT(resumed->series()[restored_samples].step, last.step);
  // And a version-3 checkpoint of the resumed run round-trips with the new fields.
  auto again = make(*scene);
  ASSERT_TRUE(again->restore(resumed->checkpoint()).ok());
  ASSERT_EQ(again->series().size(), resumed->series().size());
  const Progress& before = resumed->series().back();
  const Progress& after = again->series().back();
  EXPECT_EQ(std::isnan(after.inertial_number), std::isnan(before.inertial_number));
  if (!std::isnan(before.inertial_number)) {
    EXPECT_EQ(after.inertial_number, before.inertial_number);
  }
  EXPECT_EQ(again->state_hash(), resumed->state_hash());
}

// A force-controlled job interrupted under checkpoint version 3 (before samples recorded the
// applied load) resumes: its restored samples have none, the samples it takes from then on
// carry F(t), and a version-4 checkpoint of it round-trips them.
// tests/data/force_grain_checkpoint_v3.bin: step 2000 of the scene beside it (tests/data/README.md).
TEST(RunLoop, AVersionThreeCheckpointResumesAndItsNewSamplesCarryTheAppliedLoad) {
  const std::string data = std::string(CRUSH_SOURCE_DIR) + "/tests/data/";
  Result<SceneSpec> scene = load_scene_file(data + "force_grain_checkpoint_v3.json");
  ASSERT_TRUE(scene.ok()) << scene.error().message;
  std::ifstream file(data + "force_grain_checkpoint_v3.bin", std::ios::binary);
  const std::vector<std::uint8_t> bytes{std::istreambuf_iterator<char>(file),
                                        std::istreambuf_iterator<char>()};
  ASSERT_EQ(bytes.size(), 13387u);
  ASSERT_EQ(bytes[0], 3u) << "written by checkpoint version 3";
  auto resumed = make(*scene);
  auto twin = make(*scene);
  ASSERT_TRUE(resumed && twin);
  ASSERT_TRUE(resumed->restore(bytes).ok());
  ASSERT_TRUE(twin->restore(bytes).ok());
  ASSERT_EQ(resumed->world().step_count(), 2000);
  ASSERT_EQ(resumed->phase(), Phase::kLoading);
  const std::size_t restored_samples = resumed->series().size();
  ASSERT_GT(restored_samples, 0u);
  for (const Progress& p : resumed->series())
    EXPECT_TRUE(std::isnan(p.applied_load)) << "version 3 did not record it, step " << p.step;
  for (int step = 2000; step < 2600; ++step) {
    ASSERT_TRUE(resumed->advance().ok());
    ASSERT_TRUE(twin->advance().ok());
  }
  EXPECT_EQ(resumed->state_hash(), twin->state_hash());
  ASSERT_GT(resumed->series().size(), restored_samples);
  const double rate = scene->loading.rate;
  for (std::size_t k = restored_samples; k < resumed->series().size(); ++k) {
    const Progress& p = resumed->series()[k];
    EXPECT_GT(p.applied_load, 0.0) << p.step;
    if (k > restored_samples) {  // the ramp: F grows by the rate times the time between samples
      const Progress& before = resumed->series()[k - 1];
      EXPECT_NEAR(p.applied_load - before.applied_load, rate * (p.time - before.time),
                  1e-6 * p.applied_load) << p.step;
    }
  }
  auto again = make(*scene);
  ASSERT_TRUE(again->restore(resumed->checkpoint()).ok());
  ASSERT_EQ(again->series().size(), resumed->series().size());
  for (std::size_t k = 0; k < again->series().size(); ++k) {
    const double before = resumed->series()[k].applied_load, after = again->series()[k].applied_load;
    EXPECT_TRUE(std::isnan(before) ? std::isnan(after) : after == before) << k;
  }
  EXPECT_EQ(again->state_hash(), resumed->state_hash());
}

TEST(RunLoop, ACorruptCheckpointIsRefused) {
  auto sim = make(quick("single_grain"));
  ASSERT_TRUE(sim);
  for (int step = 0; step < 100; ++step)
    ASSERT_TRUE(sim->advance().ok());
  std::vector<std::uint8_t> bytes = sim->checkpoint();
  bytes.resize(bytes.size() / 2);
  auto other = make(quick("single_grain"));
  EXPECT_FALSE(other->restore(bytes).ok());
  EXPECT_FALSE(other->restore({}).ok());
}

// A checkpoint refused halfway (its world read, its fracture state cut off, or its last byte
// changed) leaves the run it was given to exactly as it was: restore reads in place and walks
// the previous state back in.
TEST(RunLoop, ARefusedCheckpointLeavesTheRunAsItWas) {
  const SceneSpec scene = quick("single_grain");
  auto source = make(scene);
  auto target = make(scene);
  auto twin = make(scene);
  ASSERT_TRUE(source && target && twin);
  for (int step = 0; step < 17000; ++step)  // past the first breaks: fracture state to restore
    ASSERT_TRUE(source->advance().ok());
  for (int step = 0; step < 300; ++step) {
    ASSERT_TRUE(target->advance().ok());
    ASSERT_TRUE(twin->advance().ok());
  }
  const std::vector<std::uint8_t> good = source->checkpoint();
  std::vector<std::uint8_t> cut = good;
  cut.resize(cut.size() - 40);  // inside the series, after the world and the fracture stage
  std::vector<std::uint8_t> longer = good;
  longer.push_back(0);
  for (const auto* bad : {&cut, &longer}) {
    const Status refused = target->restore(*bad);
    EXPECT_FALSE(refused.ok());
    EXPECT_EQ(target->state_hash(), twin->state_hash());
    EXPECT_EQ(target->phase(), twin->phase());
    EXPECT_EQ(target->series().size(), twin->series().size());
    EXPECT_EQ(target->fragment_table().size(), twin->fragment_table().size());
    EXPECT_EQ(target->checkpoint().size(), twin->checkpoint().size());
  }
  EXPECT_NE(target->restore(cut).error().message.find("checkpoint: "), std::string::npos);
  for (int step = 0; step < 300; ++step) {  // and it runs on as its twin does
    ASSERT_TRUE(target->advance().ok());
    ASSERT_TRUE(twin->advance().ok());
  }
  EXPECT_EQ(target->state_hash(), twin->state_hash());
  ASSERT_TRUE(target->restore(good).ok());
  EXPECT_EQ(target->state_hash(), source->state_hash());
}

TEST(RunLoop, ASceneWithoutFractureNeverEntersTheFractureStage) {
  SceneSpec scene = quick("single_grain");
  scene.fracture.reset();
  scene.loading.stop = StopSpec{};
  scene.loading.stop.time = 0.05;
  auto sim = make(scene);
  ASSERT_TRUE(sim);
  ASSERT_TRUE(sim->run().ok());
  EXPECT_FALSE(sim->has_fracture_stage());
  EXPECT_EQ(sim->fracture_passes(), 0);
  EXPECT_GT(sim->current().step, 1000);
}

TEST(RunLoop, AFrictionlessSceneNeverEntersTheConeProjection) {
  for (const double mu : {0.0, 0.3}) {
    SceneSpec scene = quick("packed_bed");
    scene.material.grain_friction = mu;
    scene.material.wall_friction = 0.0;
    scene.preparation.max_time = 0.3;  // long enough for the falling grains to meet
    scene.loading.stop = StopSpec{};
    scene.loading.stop.time = 0.01;
    auto sim = make(scene);
    ASSERT_TRUE(sim);
    ASSERT_TRUE(sim->run().ok());
    if (mu == 0.0) {
      EXPECT_EQ(sim->cone_solves(), 0);
    } else {
      EXPECT_GT(sim->cone_solves(), 0);
    }
  }
}


}  // namespace
}  // namespace crush::scene
