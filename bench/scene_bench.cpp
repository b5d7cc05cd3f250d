// A scene run as a benchmark: wall time, steps, fragments, steps that ended at the sweep cap,
// and the step rate against the fragment count, as one JSON object per realization.
//   ./build/bench/bench/scene_bench SCENE [realizations=1] [phase=all|preparation]
//   ./build/bench/bench/scene_bench SCENE 1 all save STEP FILE   # checkpoint at STEP, then stop
//   ./build/bench/bench/scene_bench SCENE 1 all from FILE STEPS  # STEPS steps from a checkpoint
// With phase "preparation" each realization stops when loading would begin (deposition
// benchmarks) and reports the settled bed's packing fraction and coordination number. "save"
// and "from" time one stretch of a run from one state, so that two builds of the solver are
// compared on the same steps: a whole run that breaks grains takes another path after the
// first round-off difference, and its cost with it.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <map>
#include <string>
#include <vector>

#include "scene_args.h"
#include "crush/scene/simulation.h"
#include "crush/scene/units.h"

using namespace crush;

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Grain volume over the volume of the cylinder up to the highest grain point (engine units).
double packing_fraction(const dynamics::World& world) {
  const auto& wall = world.container().side_wall;
  if (!wall)
    return 0.0;
  double volume = 0.0;
  for (const dynamics::Body& body : world.bodies())
    volume += body.shape->volume;
  const double height = world.highest_grain_point() - world.container().bottom_height;
  return volume / (M_PI * wall->radius * wall->radius * height);
}

// Mean number of grain-grain contact pairs per grain (pairs with a positive normal impulse).
double coordination_number(const dynamics::World& world) {
  std::map<std::pair<int, int>, bool> pairs;
  for (const dynamics::ContactRecord& c : world.contacts()) {
    if (c.body_a >= 0 && c.impulse.dot(c.normal) > 0.0)
      pairs[{c.body_a, c.body_b}] = true;
  }
  return world.bodies().empty() ? 0.0
                                : 2.0 * static_cast<double>(pairs.size()) /
                                      static_cast<double>(world.bodies().size());
}

}  // namespace

int main(int argc, char** argv) {
  const std::optional<bench::SceneArgs> args =
      bench::scene_args(argc, argv, "scene_bench SCENE [realizations] [all|preparation]", 1);
  if (!args)
    return 2;
  const int realizations = args->realizations;
  const bool preparation_only = argc > 3 && std::string(argv[3]) == "preparation";
  const std::string stretch = argc > 4 ? argv[4] : "";  // "save" or "from"
  if (!stretch.empty() && (argc != 7 || (stretch != "save" && stretch != "from") ||
                           realizations != 1 || std::atoll(argv[stretch == "save" ? 5 : 6]) < 1)) {
    std::fprintf(stderr, "usage: scene_bench SCENE 1 all save STEP FILE | from FILE STEPS "
                         "(STEP, STEPS >= 1)\n");
    return 2;
  }
  const std::int64_t save_at = stretch == "save" ? std::atoll(argv[5]) : -1;
  const std::int64_t stretch_steps = stretch == "from" ? std::atoll(argv[6]) : -1;
  std::printf("[\n");
  for (int r = 0; r < realizations; ++r) {
    const scene::SceneSpec scene = bench::realization(args->spec, r);
    const auto start = std::chrono::steady_clock::now();
    const std::unique_ptr<scene::Simulation> created = bench::simulation_or_report(scene);
    if (!created)
      return 2;
    scene::Simulation& simulation = *created;
    if (stretch == "from") {
      std::ifstream in(argv[5], std::ios::binary);
      const std::vector<std::uint8_t> bytes{std::istreambuf_iterator<char>(in), {}};
      if (Status restored = simulation.restore(bytes); !in || !restored) {
        std::fprintf(stderr, "%s: %s\n", argv[5],
                     restored ? "cannot be read" : restored.error().message.c_str());
        return 2;
      }
    }
    // Step rate by fragment count: buckets 1, 2-3, 4-7, ... (powers of two).
    std::map<int, std::pair<double, std::int64_t>> by_fragments;  // bucket -> (seconds, steps)
    std::int64_t sweeps = 0, steps = 0, block_solves = 0, halved_steps = 0;
    // Steps that ended at the cap, by the decade of the residual they reached (how far from
    // converged: just above the tolerance, or a jam).
    std::map<int, std::int64_t> capped_by_decade;
    dynamics::StageTimes stages;  // summed over the steps
    double last_report = 0.0;
    while (simulation.phase() != scene::Phase::kDone && steps != stretch_steps) {
      if (preparation_only && simulation.phase() == scene::Phase::kLoading)
        break;
      if (simulation.world().step_count() == save_at) {
        const std::vector<std::uint8_t> bytes = simulation.checkpoint();
        std::ofstream(argv[6], std::ios::binary)
            .write(reinterpret_cast<const char*>(bytes.data()),
                   static_cast<std::streamsize>(bytes.size()));
        std::fprintf(stderr, "saved step %lld to %s\n", static_cast<long long>(save_at), argv[6]);
        return 0;
      }
      const auto step_start = std::chrono::steady_clock::now();
      Result<scene::Phase> phase = simulation.advance();
      if (!phase) {
        std::fprintf(stderr, "realization %d: %s\n", r, phase.error().message.c_str());
        return 1;
      }
      const double step_seconds = seconds_since(step_start);
      const int fragments = static_cast<int>(simulation.world().bodies().size());
      const int bucket = 1 << static_cast<int>(std::floor(std::log2(std::max(fragments, 1))));
      by_fragments[bucket].first += step_seconds;
      ++by_fragments[bucket].second;
      sweeps += simulation.last_report().solver.sweeps;
      block_solves += simulation.last_report().solver.block_solves;
      halved_steps += simulation.last_report().sub_steps > 1;
      if (const dynamics::SolverStats& solver = simulation.last_report().solver;
          !solver.converged && solver.residual > 0.0) {
        ++capped_by_decade[static_cast<int>(std::floor(std::log10(solver.residual)))];
      }
      stages += simulation.last_report().times;
      ++steps;
      const double elapsed = seconds_since(start);
      if (elapsed - last_report > 10.0) {
        last_report = elapsed;
        const scene::Progress p = simulation.current();
        std::fprintf(stderr, "  %.0f s: t %.3f s, h %.4f m, F %.0f N, %d pieces, %d contacts, "
                             "%d sweeps, capped %lld, kinetic energy %.3g J\n",
                     elapsed, p.time, p.plate_height, p.plate_force, p.fragments, p.contacts,
                     p.sweeps, static_cast<long long>(simulation.sweep_cap_steps()),
                     simulation.last_report().kinetic_energy * scene::units::kEnergy);
      }
    }
    const double wall = seconds_since(start);
    const scene::Progress p = simulation.current();
    std::printf("%s  {\"scene\": \"%s\", \"seed\": %llu, \"wall_s\": %.2f, \"steps\": %lld, "
                "\"simulated_s\": %.4f, \"fragments\": %d, \"fragment_records\": %d, "
                "\"sweep_cap_steps\": %lld, \"sweeps_per_step\": %.1f, \"block_solves\": %lld, "
                "\"halved_steps\": %lld, \"plate_height_m\": %.5f, "
                "\"stop\": \"%s\"",
                r ? ",\n" : "", argv[1], static_cast<unsigned long long>(scene.seed), wall,
                static_cast<long long>(steps), p.time, p.fragments, p.fragments_ever,
                static_cast<long long>(simulation.sweep_cap_steps()),
                steps ? static_cast<double>(sweeps) / static_cast<double>(steps) : 0.0,
                static_cast<long long>(block_solves), static_cast<long long>(halved_steps),
                p.plate_height,
                preparation_only ? simulation.preparation_end().c_str()
                                 : simulation.stop_reason().c_str());
    if (preparation_only) {
      std::printf(", \"packing_fraction\": %.4f, \"coordination\": %.3f",
                  packing_fraction(simulation.world()), coordination_number(simulation.world()));
    }
    std::printf(", \"stage_s\": {\"pose_shapes\": %.2f, \"wall_contacts\": %.2f, "
                "\"broad_phase\": %.2f, \"narrow_phase\": %.2f, "
                "\"free_velocities\": %.2f, \"assemble_problem\": %.2f, "
                "\"solve_contacts\": %.2f, \"integrate_positions\": %.2f}",
                stages.pose_shapes, stages.wall_contacts, stages.broad_phase, stages.narrow_phase,
                stages.free_velocities, stages.assemble_problem, stages.solve_contacts,
                stages.integrate_positions);
    std::printf(", \"capped_steps_by_residual_decade\": {");
    for (auto it = capped_by_decade.begin(); it != capped_by_decade.end(); ++it)
      std::printf("%s\"1e%d\": %lld", it == capped_by_decade.begin() ? "" : ", ", it->first,
                  static_cast<long long>(it->second));
    std::printf("}");
    std::printf(", \"steps_per_s_by_pieces\": {");
    bool first = true;
    for (const auto& [bucket, totals] : by_fragments) {
      std::printf("%s\"%d\": %.1f", first ? "" : ", ", bucket,
                  static_cast<double>(totals.second) / totals.first);
      first = false;
    }
    std::printf("}}");
    std::fflush(stdout);
  }
  std::printf("\n]\n");
  return 0;
}
