// Contact-dynamics scenarios: a bed deposited in the cylinder and compressed under the paper's
// force ramp, timed stage by stage. Run as one long iteration each; JSON for comparisons:
//   ./build/bench/bench/dynamics_bench --benchmark_format=json > dynamics.json
#include <algorithm>

#include <benchmark/benchmark.h>

#include "crush/dynamics/world.h"
#include "support/grain_lattice.h"
#include "support/world_settings.h"

namespace crush::dynamics {
namespace {

struct PhaseTotals {
  double seconds = 0.0;
  std::int64_t steps = 0;
  std::int64_t particle_steps = 0;
  std::int64_t contacts = 0;
  std::int64_t sweeps = 0;
  std::int64_t contact_updates = 0;
  StageTimes stages;

  void add(const StepReport& report, std::size_t grains) {
    const StageTimes& t = report.times;
    const double step_seconds = t.total();
    seconds += step_seconds;
    ++steps;
    particle_steps += static_cast<std::int64_t>(grains);
    contacts += report.contact_count;
    sweeps += report.solver.sweeps;
    contact_updates += report.solver.contact_updates;
    stages += t;
  }

  void report_to(benchmark::State& state, const std::string& prefix) const {
    const double n = static_cast<double>(std::max<std::int64_t>(steps, 1));
    state.counters[prefix + "particle_steps_per_s"] = static_cast<double>(particle_steps) / seconds;
    state.counters[prefix + "contacts_per_step"] = static_cast<double>(contacts) / n;
    state.counters[prefix + "sweeps_per_step"] = static_cast<double>(sweeps) / n;
    state.counters[prefix + "contact_updates_per_s"] =
        static_cast<double>(contact_updates) / stages.solve_contacts;
    state.counters[prefix + "ms_detect_per_step"] = 1e3 * stages.detection() / n;
    state.counters[prefix + "ms_assemble_per_step"] = 1e3 * stages.assemble_problem / n;
    state.counters[prefix + "ms_solve_per_step"] = 1e3 * stages.solve_contacts / n;
    state.counters[prefix + "ms_other_per_step"] =
        1e3 * (stages.pose_shapes + stages.free_velocities + stages.integrate_positions) / n;
  }
};

// Arguments: grains, deposition steps, loading steps. Cylinder radius 7 l_c (the paper's bed,
// 0.175 m), grain friction 0.4, frictionless walls, the paper's dt and force rate (1.2 kN/s).
void BM_BedDepositionAndCompression(benchmark::State& state) {
  const int grains = static_cast<int>(state.range(0));
  const int deposition_steps = static_cast<int>(state.range(1));
  const int loading_steps = static_cast<int>(state.range(2));
  for (auto _ : state) {
    WorldSettings settings = testing::world_settings();
    settings.time_step = testing::kPaperTimeStep;
    settings.grain_friction = 0.4;
    settings.wall_friction = 0.0;
    World world(settings, Container{0.0, std::nullopt, collision::CylinderWall{0.0, 0.0, 7.0}});
    testing::add_lattice_of_grains(world, grains, 7.0, 1);
    PhaseTotals deposition, compression;
    for (int step = 0; step < deposition_steps; ++step) {
      Result<StepReport> report = world.step();
      if (!report) {
        state.SkipWithError(report.error().message.c_str());
        return;
      }
      deposition.add(*report, world.bodies().size());
    }
    TopPlate plate;
    plate.mode = TopPlateMode::kForce;
    plate.mass = 25.0;  // 1 kg in m_c = rho_c l_c^3
    plate.height = testing::highest_vertex(world) + 0.01;
    plate.force_rate = 1200.0 / 0.38281 * 0.050508;  // 1.2 kN/s in F_c / t_c
    if (!world.place_top_plate(plate).ok()) {
      state.SkipWithError("could not place the top plate");
      return;
    }
    for (int step = 0; step < loading_steps; ++step) {
      Result<StepReport> report = world.step();
      if (!report) {
        state.SkipWithError(report.error().message.c_str());
        return;
      }
      compression.add(*report, world.bodies().size());
    }
    deposition.report_to(state, "deposit_");
    compression.report_to(state, "compress_");
    state.counters["final_kinetic_energy"] = 0.0;
    for (const Body& b : world.bodies())
      state.counters["final_kinetic_energy"] += b.kinetic_energy();
  }
}
BENCHMARK(BM_BedDepositionAndCompression)
    ->Args({200, 6000, 2000})
    ->Args({500, 12000, 3000})
    ->Iterations(1)
    ->Unit(benchmark::kSecond);

}  // namespace
}  // namespace crush::dynamics

BENCHMARK_MAIN();
