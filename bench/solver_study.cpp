// Solver settings compared on one dense bed: the paper's bed (cylinder 0.175 m, grains of
// 0.025 m, mu_p 0.4, dt 5e-5 s) deposited from the lattice, then pressed by a 1 kg plate under
// the paper's force ramp (1.2 kN/s). Every configuration continues from the same checkpoint
// for the same number of steps, and is compared with a reference solved to tolerance 1e-6.
//
//   ./build/bench/bench/solver_study [grains=500] [steps=30] [cache=out/solver_study_bed.bin]
//
// The first run deposits the bed (time-consuming) and stores it in `cache`; later runs load it.
// Prints a table and writes JSON (one object per configuration) to stdout after the table.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "crush/dynamics/world.h"
#include "support/grain_lattice.h"

namespace crush::dynamics {
namespace {

struct Configuration {
  std::string name;
  SolverSettings solver;
};

struct Outcome {
  double sweeps_per_step = 0.0;
  double ms_per_step = 0.0;
  double contacts_per_step = 0.0;
  double updates_per_second = 0.0;
  double mean_residual = 0.0;
  int capped_steps = 0;
  std::vector<Vec3> positions;
  double plate_height = 0.0;
};

constexpr double kCylinderRadius = 7.0;  // 0.175 m in l_c

WorldSettings bed_settings(const SolverSettings& solver) {
  WorldSettings settings;
  settings.time_step = testing::kPaperTimeStep;
  settings.grain_friction = 0.4;
  settings.wall_friction = 0.0;
  settings.solver = solver;
  return settings;
}

World make_world(const SolverSettings& solver) {
  return World(bed_settings(solver),
               Container{0.0, std::nullopt, collision::CylinderWall{0.0, 0.0, kCylinderRadius}});
}

// The deposited and lightly pressed bed, from the cache or made now.
std::vector<std::uint8_t> prepared_bed(int grains, const std::string& cache) {
  if (std::ifstream in(cache, std::ios::binary); in) {
    std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                    std::istreambuf_iterator<char>());
    std::fprintf(stderr, "loaded %s\n", cache.c_str());
    return bytes;
  }
  SolverSettings fast;
  fast.tolerance = 1e-3;
  fast.max_sweeps = 300;
  World world = make_world(fast);
  testing::add_lattice_of_grains(world, grains, kCylinderRadius, 1);
  const auto start = std::chrono::steady_clock::now();
  for (int step = 0; step < 40000; ++step) {
    Result<StepReport> report = world.step();
    if (!report) {
      std::fprintf(stderr, "deposition failed: %s\n", report.error().message.c_str());
      std::exit(1);
    }
    if (step % 1000 == 0) {
      std::fprintf(stderr, "deposit step %d: KE %.3g, %d contacts, %d sweeps\n", step,
                   report->kinetic_energy, report->contact_count, report->solver.sweeps);
    }
    if (step > 4000 && report->kinetic_energy < 1e-4 * grains)
      break;
  }
  std::fprintf(stderr, "deposited in %.1f s\n",
               std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  TopPlate plate;
  plate.mode = TopPlateMode::kForce;
  plate.mass = 25.0;  // 1 kg in m_c = rho_c l_c^3
  plate.height = testing::highest_vertex(world) + 0.01;
  plate.force_rate = 1200.0 / 0.38281 * 0.050508;  // 1.2 kN/s in F_c / t_c
  plate.force_at_start = 5000.0 / 0.38281;         // start at 5 kN: a loaded, jammed bed
  if (!world.place_top_plate(plate).ok())
    std::exit(1);
  for (int step = 0; step < 2000; ++step) {
    if (!world.step()) {
      std::fprintf(stderr, "pressing failed\n");
      std::exit(1);
    }
  }
  ByteWriter out;
  world.save(out);
  std::vector<std::uint8_t> bytes = out.take();
  std::ofstream(cache, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  return bytes;
}

Outcome run(const Configuration& configuration, const std::vector<std::uint8_t>& bed, int steps) {
  World world = make_world(configuration.solver);
  ByteReader in(bed);
  if (!world.restore(in).ok())
    std::exit(1);
  Outcome outcome;
  double seconds = 0.0;
  std::int64_t sweeps = 0, contacts = 0, updates = 0;
  for (int step = 0; step < steps; ++step) {
    Result<StepReport> report = world.step();
    if (!report) {
      std::fprintf(stderr, "%s: %s\n", configuration.name.c_str(), report.error().message.c_str());
      std::exit(1);
    }
    seconds += report->times.solve_contacts;
    sweeps += report->solver.sweeps;
    contacts += report->contact_count;
    updates += report->solver.contact_updates;
    outcome.mean_residual += report->solver.residual / steps;
    outcome.capped_steps += !report->solver.converged;
  }
  outcome.sweeps_per_step = static_cast<double>(sweeps) / steps;
  outcome.ms_per_step = 1e3 * seconds / steps;
  outcome.contacts_per_step = static_cast<double>(contacts) / steps;
  outcome.updates_per_second = static_cast<double>(updates) / seconds;
  for (const Body& body : world.bodies())
    outcome.positions.push_back(body.position);
  outcome.plate_height = world.top_plate_height();
  return outcome;
}

}  // namespace
}  // namespace crush::dynamics

int main(int argc, char** argv) {
  using namespace crush::dynamics;
  const int grains = argc > 1 ? std::atoi(argv[1]) : 500;
  const int steps = argc > 2 ? std::atoi(argv[2]) : 30;
  const std::string cache = argc > 3 ? argv[3] : "out/solver_study_bed.bin";
  const std::vector<std::uint8_t> bed = prepared_bed(grains, cache);

  auto settings = [](double tolerance, double relaxation, SolverAcceleration acceleration,
                     int threads = 1, ConvergenceCriterion criterion =
                                          ConvergenceCriterion::kVelocityResidual) {
    SolverSettings s;
    s.threads = threads;
    s.criterion = criterion;
    s.tolerance = tolerance;
    s.max_sweeps = 1000;  // the scene default
    s.relaxation = relaxation;
    s.acceleration = acceleration;
    return s;
  };
  const auto none = SolverAcceleration::kNone;
  const auto nncg = SolverAcceleration::kNonsmoothConjugateGradient;
  std::vector<Configuration> configurations = {
      {"reference: NNCG, tol 1e-6", settings(1e-6, 1.0, nncg)},
      {"GS", settings(1e-4, 1.0, none)},
      {"SOR 1.3", settings(1e-4, 1.3, none)},
      {"SOR 1.6", settings(1e-4, 1.6, none)},
      {"NNCG", settings(1e-4, 1.0, nncg)},
      {"NNCG + SOR 1.3", settings(1e-4, 1.3, nncg)},
      {"GS, impulse-change criterion", settings(1e-4, 1.0, none, 1, ConvergenceCriterion::kImpulseChange)},
      {"NNCG, coloured, 2 threads", settings(1e-4, 1.0, nncg, 2)},
  };
  std::vector<Outcome> outcomes;
  for (const Configuration& c : configurations)
    outcomes.push_back(run(c, bed, steps));


  const Outcome& reference = outcomes.front();
  std::printf("| configuration | sweeps/step | ms/step (solve) | contact-updates/s | residual | "
              "capped steps | position error [l_c] |\n| --- | --- | --- | --- | --- | --- | --- |\n");
  std::string json = "[";
  for (std::size_t i = 0; i < configurations.size(); ++i) {
    const Outcome& o = outcomes[i];
    double error = 0.0;
    for (std::size_t b = 0; b < o.positions.size(); ++b)
      error += (o.positions[b] - reference.positions[b]).norm() /
               static_cast<double>(o.positions.size());
    std::printf("| %s | %.1f | %.2f | %.2e | %.1e | %d | %.1e |\n", configurations[i].name.c_str(),
                o.sweeps_per_step, o.ms_per_step, o.updates_per_second, o.mean_residual,
                o.capped_steps, error);
    char line[512];
    std::snprintf(line, sizeof line,
                  "%s{\"name\": \"%s\", \"sweeps_per_step\": %.3f, \"ms_solve_per_step\": %.4f, "
                  "\"contacts_per_step\": %.1f, \"contact_updates_per_s\": %.4g, "
                  "\"mean_residual\": %.3g, \"capped_steps\": %d, \"position_error\": %.3g}",
                  i ? ", " : "", configurations[i].name.c_str(), o.sweeps_per_step, o.ms_per_step,
                  o.contacts_per_step, o.updates_per_second, o.mean_residual, o.capped_steps,
                  error);
    json += line;
  }
  std::printf("\n%s]\n", json.c_str());
  return 0;
}
