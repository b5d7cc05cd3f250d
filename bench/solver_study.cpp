// Solver settings compared on one dense bed: the paper's bed (cylinder 0.175 m, grains of
// 0.025 m, mu_p 0.4, dt 5e-5 s) deposited from the lattice, then pressed by a 1 kg plate under
// the paper's force ramp (1.2 kN/s). Every configuration continues from the same checkpoint
// for the same number of steps, and is compared with a reference solved to tolerance 1e-6.
//
//   ./build/bench/bench/solver_study [grains=500] [steps=30] [cache=out/solver_study_bed.bin]
//   ./build/bench/bench/solver_study 500 30 CACHE convergence [gs|nncg|all] [mu=0.4] [relaxation=1]
//   ./build/bench/bench/solver_study 500 30 CACHE threads   # GS and NNCG at 1 and 2 threads
//   ./build/bench/bench/solver_study 500 100 CACHE accuracy  # what the cap and tolerance change
//   ./build/bench/bench/solver_study 500 1000 CACHE accuracy against-default  # longer, fewer rules
//   ./build/bench/bench/solver_study 500 1000 CACHE accuracy time-steps  # larger steps, same time
//
// The accuracy form runs each stop rule for `steps` steps and compares what the fracture
// criterion and the plate read with a reference solved 30 times longer: each grain's contact
// load (sum of |F| over its contacts), the walls' forces, the plate's height, positions and the
// deepest overlap.
//
// The second form solves one step of the cached bed at sweep caps from 10 to 3 000 and prints
// the residual reached at each, then (on stderr) where the error sits at 1 000 sweeps: by
// contact kind, by impulse state (open, sticking, sliding) and the worst contacts. With mu = 0
// the same bed is solved frictionless, which separates the slow modes of the packing from
// the cost of friction.
// The first run deposits the bed (time-consuming) and stores it in `cache`; later runs load it.
// Prints a table and writes JSON (one object per configuration) to stdout after the table.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "crush/dynamics/world.h"
#include "support/grain_lattice.h"
#include "support/world_settings.h"

namespace crush::dynamics {
namespace {

struct Configuration {
  std::string name;
  SolverSettings solver;
  double time_step_factor = 1.0;  // of the paper's step; the run covers the same simulated time
};

struct Outcome {
  double sweeps_per_step = 0.0;
  double ms_per_step = 0.0;
  double contacts_per_step = 0.0;
  double updates_per_second = 0.0;
  double mean_residual = 0.0;
  int capped_steps = 0;
  std::vector<Vec3> positions;
  std::vector<double> grain_loads;  // per grain: sum of |force| over its contacts, last step
  std::array<Vec3, 3> wall_force{};  // last step
  double deepest_overlap = 0.0;       // max over the last step's contacts of -gap
  double plate_height = 0.0;
  SweepOrder order = SweepOrder::kSequential;
};

constexpr double kCylinderRadius = 7.0;  // 0.175 m in l_c

constexpr double kGrainFriction = 0.4;  // the paper's mu_p

constexpr int kSceneSweepCap = 1000;  // the scene default of solver.maxSweeps

SolverSettings solver_settings(double tolerance, int max_sweeps, SolverAcceleration acceleration,
                               double relaxation = 1.0, int threads = 1,
                               ConvergenceCriterion criterion =
                                   ConvergenceCriterion::kVelocityResidual) {
  SolverSettings s;
  s.tolerance = tolerance;
  s.max_sweeps = max_sweeps;
  s.acceleration = acceleration;
  s.relaxation = relaxation;
  s.threads = threads;
  s.criterion = criterion;
  return s;
}

WorldSettings bed_settings(const SolverSettings& solver, double grain_friction) {
  WorldSettings settings = testing::world_settings();
  settings.time_step = testing::kPaperTimeStep;
  settings.grain_friction = grain_friction;
  settings.wall_friction = 0.0;
  settings.solver = solver;
  return settings;
}

World make_world(const SolverSettings& solver, double grain_friction = kGrainFriction) {
  return World(bed_settings(solver, grain_friction),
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
  if (configuration.time_step_factor != 1.0) {
    const SolverSettings& solver = configuration.solver;
    if (!world.set_stepping(world.settings().time_step * configuration.time_step_factor,
                            solver.tolerance, solver.max_sweeps)
             .ok()) {
      std::exit(1);
    }
    steps = static_cast<int>(std::lround(steps / configuration.time_step_factor));
  }
  Outcome outcome;
  double seconds = 0.0;
  std::int64_t sweeps = 0, contacts = 0, updates = 0;
  std::array<Vec3, 3> last_wall_force{};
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
    outcome.order = report->solver.order;
    last_wall_force = report->wall_force;
  }
  outcome.sweeps_per_step = static_cast<double>(sweeps) / steps;
  outcome.ms_per_step = 1e3 * seconds / steps;
  outcome.contacts_per_step = static_cast<double>(contacts) / steps;
  outcome.updates_per_second = static_cast<double>(updates) / seconds;
  for (const Body& body : world.bodies())
    outcome.positions.push_back(body.position);
  outcome.grain_loads.assign(world.bodies().size(), 0.0);
  for (const ContactRecord& record : world.contacts()) {
    const double load = record.impulse.norm() / world.settings().time_step;  // a force
    outcome.grain_loads[static_cast<std::size_t>(record.body_b)] += load;
    if (record.body_a >= 0)
      outcome.grain_loads[static_cast<std::size_t>(record.body_a)] += load;
    outcome.deepest_overlap = std::max(outcome.deepest_overlap, -record.gap);
  }
  outcome.wall_force = last_wall_force;
  outcome.plate_height = world.top_plate_height();
  return outcome;
}

// What a stop rule changes in what the later stages read, against a reference: the rms and
// largest relative error of the grains' contact loads (the fracture criterion reads these),
// the bottom wall's force, the plate's height and the grains' positions.
enum class AccuracyReference { kLongSweeps, kSceneDefault, kTimeSteps };

void accuracy_study(const std::vector<std::uint8_t>& bed, int steps, AccuracyReference mode) {
  const auto rule = [](double tolerance, int cap, SolverAcceleration acceleration) {
    return solver_settings(tolerance, cap, acceleration);
  };
  const auto gs = SolverAcceleration::kNone;
  const auto nncg = SolverAcceleration::kNonsmoothConjugateGradient;
  std::vector<Configuration> configurations = {
      {"reference: NNCG, tol 1e-7, cap 10 000", rule(1e-7, 10000, nncg)},
      {"NNCG, tol 1e-7, cap 3 000", rule(1e-7, 3000, nncg)},
      {"NNCG, tol 1e-4, cap 1 000 (scene default)", rule(1e-4, 1000, nncg)},
      {"NNCG, tol 1e-3, cap 1 000", rule(1e-3, 1000, nncg)},
      {"NNCG, tol 1e-4, cap 300", rule(1e-4, 300, nncg)},
      {"NNCG, tol 1e-4, cap 100", rule(1e-4, 100, nncg)},
      {"NNCG, tol 1e-4, cap 30", rule(1e-4, 30, nncg)},
      {"NNCG, tol 1e-4, cap 10", rule(1e-4, 10, nncg)},
      {"GS, tol 1e-4, cap 100", rule(1e-4, 100, gs)},
  };
  if (mode == AccuracyReference::kTimeSteps) {  // the same simulated time at larger steps
    configurations = {
        {"reference: NNCG, tol 1e-4, cap 1 000, the paper's step", rule(1e-4, 1000, nncg)},
        {"NNCG, cap 100, the paper's step", rule(1e-4, 100, nncg)},
        {"NNCG, cap 100, 2 x the paper's step", rule(1e-4, 100, nncg), 2.0},
        {"NNCG, cap 100, 4 x the paper's step", rule(1e-4, 100, nncg), 4.0},
        {"NNCG, cap 1 000, 4 x the paper's step", rule(1e-4, 1000, nncg), 4.0}};
  }
  if (mode == AccuracyReference::kSceneDefault) {  // longer runs: the scene default is the reference
    configurations = {{"reference: NNCG, tol 1e-4, cap 1 000 (scene default)", rule(1e-4, 1000, nncg)},
                       {"NNCG, tol 1e-4, cap 100", rule(1e-4, 100, nncg)},
                       {"NNCG, tol 1e-4, cap 30", rule(1e-4, 30, nncg)},
                       {"NNCG, tol 1e-4, cap 10", rule(1e-4, 10, nncg)}};
  }
  std::vector<Outcome> outcomes;
  for (const Configuration& c : configurations) {
    outcomes.push_back(run(c, bed, steps));
    std::fprintf(stderr, "%s: %.1f sweeps/step, %.1f ms/step\n", c.name.c_str(),
                 outcomes.back().sweeps_per_step, outcomes.back().ms_per_step);
  }
  const Outcome& reference = outcomes.front();
  double mean_load = 0.0;
  for (double load : reference.grain_loads)
    mean_load += load / static_cast<double>(reference.grain_loads.size());
  const double bottom = reference.wall_force[kBottomPlate].z();
  std::printf("| stop rule | sweeps/step | ms/step (solve) | residual | capped | grain load error, rms "
              "(max) | bottom force error | plate height error [l_c] | position error, mean "
              "(max) [l_c] | deepest overlap [l_c] |\n| --- | --- | --- | --- | --- | --- | --- | "
              "--- | --- | --- |\n");
  std::string json = "[";
  for (std::size_t i = 0; i < configurations.size(); ++i) {
    const Outcome& o = outcomes[i];
    double load_square = 0.0, load_max = 0.0, position_mean = 0.0, position_max = 0.0;
    const std::size_t grains = o.grain_loads.size();
    for (std::size_t b = 0; b < grains; ++b) {
      const double e = std::abs(o.grain_loads[b] - reference.grain_loads[b]) / mean_load;
      load_square += e * e / static_cast<double>(grains);
      load_max = std::max(load_max, e);
      const double d = (o.positions[b] - reference.positions[b]).norm();
      position_mean += d / static_cast<double>(grains);
      position_max = std::max(position_max, d);
    }
    const double bottom_error = std::abs(o.wall_force[kBottomPlate].z() - bottom) / std::abs(bottom);
    const double plate_error = std::abs(o.plate_height - reference.plate_height);
    std::printf("| %s | %.1f | %.2f | %.1e | %d | %.1e (%.1e) | %.1e | %.1e | %.1e (%.1e) | %.2e |\n",
                configurations[i].name.c_str(), o.sweeps_per_step, o.ms_per_step, o.mean_residual,
                o.capped_steps, std::sqrt(load_square), load_max, bottom_error, plate_error,
                position_mean, position_max, o.deepest_overlap);
    char line[640];
    std::snprintf(line, sizeof line,
                  "%s{\"name\": \"%s\", \"sweeps_per_step\": %.3f, \"ms_solve_per_step\": %.4f, "
                  "\"mean_residual\": %.3g, \"capped_steps\": %d, \"grain_load_error_rms\": %.3g, "
                  "\"grain_load_error_max\": %.3g, \"bottom_force_error\": %.3g, "
                  "\"plate_height_error\": %.3g, \"position_error_mean\": %.3g, "
                  "\"position_error_max\": %.3g, \"deepest_overlap\": %.3g}",
                  i ? ", " : "", configurations[i].name.c_str(), o.sweeps_per_step, o.ms_per_step,
                  o.mean_residual, o.capped_steps, std::sqrt(load_square), load_max, bottom_error,
                  plate_error, position_mean, position_max, o.deepest_overlap);
    json += line;
  }
  std::printf("\n%s]\n", json.c_str());
}


// How the residual of one step falls with the sweep cap, and where the error sits at the cap:
// by contact kind (wall or grain pair), by impulse state and by height.
void convergence_probe(const std::vector<std::uint8_t>& bed, SolverAcceleration acceleration,
                       double grain_friction, double relaxation) {
  std::printf("| sweeps | residual | solve time |\n| --- | --- | --- |\n");
  for (int cap : {10, 30, 100, 300, 1000, 3000, 10000}) {
    SolverSettings solver;
    solver.tolerance = 1e-12;
    solver.max_sweeps = cap;
    solver.acceleration = acceleration;
    solver.relaxation = relaxation;
    World world = make_world(solver, grain_friction);
    ByteReader in(bed);
    if (!world.restore(in).ok())
      std::exit(1);
    Result<StepReport> report = world.step();
    std::printf("| %d | %.3e | %.3f s |\n", cap, report->solver.residual,
                report->times.solve_contacts);
    if (cap != 1000)
      continue;
    const ContactProblem& problem = world.last_problem();
    const int grains = static_cast<int>(world.bodies().size());
    double by_kind[4] = {0, 0, 0, 0};  // grain pair, bottom, top, side
    int count_kind[4] = {0, 0, 0, 0};
    double by_state[3] = {0, 0, 0};    // open (r_n = 0), inside the cone, on its boundary
    int count_state[3] = {0, 0, 0};
    double total = 0.0;
    std::vector<std::pair<double, int>> worst;
    for (std::size_t c = 0; c < problem.contacts.size(); ++c) {
      const SolverContact& contact = problem.contacts[c];
      const double e = contact_velocity_error(problem, contact, false);
      const double e2 = e * e;
      total += e2;
      const int kind = contact.body_a >= grains ? 1 + contact.body_a - grains : 0;
      by_kind[kind] += e2;
      ++count_kind[kind];
      const double rn = contact.impulse.x(), rt = std::hypot(contact.impulse.y(), contact.impulse.z());
      const int state = rn <= 0.0 ? 0 : rt < 0.999 * contact.friction * rn ? 1 : 2;
      by_state[state] += e2;
      ++count_state[state];
      worst.push_back({e, static_cast<int>(c)});
    }
    std::sort(worst.rbegin(), worst.rend());
    for (const double share : {0.01, 0.1, 0.5}) {
      const std::size_t top = static_cast<std::size_t>(share * static_cast<double>(worst.size()));
      double part = 0.0;
      for (std::size_t i = 0; i < top; ++i)
        part += worst[i].first * worst[i].first;
      std::fprintf(stderr, "  the worst %4.0f%% of the contacts hold %5.1f%% of the squared error\n",
                   100 * share, 100 * part / total);
    }
    const char* kinds[4] = {"grain-grain", "bottom", "top", "side"};
    for (int k = 0; k < 4; ++k)
      std::fprintf(stderr, "  %-12s %5d contacts, %5.1f%% of the squared error\n", kinds[k],
                   count_kind[k], 100 * by_kind[k] / total);
    const char* states[3] = {"open", "sticking", "sliding"};
    for (int k = 0; k < 3; ++k)
      std::fprintf(stderr, "  %-12s %5d contacts, %5.1f%% of the squared error\n", states[k],
                   count_state[k], 100 * by_state[k] / total);
    std::fprintf(stderr, "  worst contacts (error / velocity scale %.3g):\n", problem.velocity_scale);
    for (int i = 0; i < 12 && i < static_cast<int>(worst.size()); ++i) {
      const SolverContact& contact = problem.contacts[worst[i].second];
      std::fprintf(stderr, "   %8.2e  bodies %d-%d  W_nn %.3g  r %.3g %.3g %.3g  mu %.2f  bias %.3g z %.3g\n",
                   worst[i].first / problem.velocity_scale, contact.body_a, contact.body_b,
                   contact.delassus(0, 0), contact.impulse.x(), contact.impulse.y(),
                   contact.impulse.z(), contact.friction, contact.gap_bias,
                   world.bodies()[contact.body_b < grains ? contact.body_b : contact.body_a].position.z());
    }
  }
}

}  // namespace
}  // namespace crush::dynamics

int main(int argc, char** argv) {
  using namespace crush::dynamics;
  const int grains = argc > 1 ? std::atoi(argv[1]) : 500;
  const int steps = argc > 2 ? std::atoi(argv[2]) : 30;
  const std::string cache = argc > 3 ? argv[3] : "out/solver_study_bed.bin";
  const std::vector<std::uint8_t> bed = prepared_bed(grains, cache);
  if (argc > 4 && std::string(argv[4]) == "convergence") {
    const std::string which = argc > 5 ? argv[5] : "all";
    const double mu = argc > 6 ? std::atof(argv[6]) : kGrainFriction;
    const double relaxation = argc > 7 ? std::atof(argv[7]) : 1.0;
    if (which == "all" || which == "gs")
      convergence_probe(bed, SolverAcceleration::kNone, mu, relaxation);
    if (which == "all" || which == "nncg")
      convergence_probe(bed, SolverAcceleration::kNonsmoothConjugateGradient, mu, relaxation);

    return 0;
  }
  if (argc > 4 && std::string(argv[4]) == "accuracy") {
    const std::string reference = argc > 5 ? argv[5] : "";
    accuracy_study(bed, steps,
                   reference == "against-default" ? AccuracyReference::kSceneDefault
                   : reference == "time-steps"    ? AccuracyReference::kTimeSteps
                                                  : AccuracyReference::kLongSweeps);
    return 0;
  }

  auto settings = [](double tolerance, double relaxation, SolverAcceleration acceleration,
                     int threads = 1, ConvergenceCriterion criterion =
                                          ConvergenceCriterion::kVelocityResidual) {
    return solver_settings(tolerance, kSceneSweepCap, acceleration, relaxation, threads,
                           criterion);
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
      {"NNCG, 2 threads", settings(1e-4, 1.0, nncg, 2)},
  };
  if (argc > 4 && std::string(argv[4]) == "threads") {  // the parallel sweep alone
    configurations = {{"GS, 1 thread", settings(1e-4, 1.0, none)},
                      {"GS, 2 threads", settings(1e-4, 1.0, none, 2)},
                      {"NNCG, 1 thread", settings(1e-4, 1.0, nncg)},
                      {"NNCG, 2 threads", settings(1e-4, 1.0, nncg, 2)}};
  }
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
    const char* order = o.order == SweepOrder::kSlabs      ? "slabs"
                        : o.order == SweepOrder::kColoured ? "coloured"
                                                           : "sequential";
    std::printf("| %s (%s) | %.1f | %.2f | %.2e | %.1e | %d | %.1e |\n", configurations[i].name.c_str(), order,
                o.sweeps_per_step, o.ms_per_step, o.updates_per_second, o.mean_residual,
                o.capped_steps, error);
    char line[512];
    std::snprintf(line, sizeof line,
                  "%s{\"name\": \"%s\", \"order\": \"%s\", \"sweeps_per_step\": %.3f, \"ms_solve_per_step\": %.4f, "
                  "\"contacts_per_step\": %.1f, \"contact_updates_per_s\": %.4g, "
                  "\"mean_residual\": %.3g, \"capped_steps\": %d, \"position_error\": %.3g}",
                  i ? ", " : "", configurations[i].name.c_str(), order, o.sweeps_per_step, o.ms_per_step,
                  o.contacts_per_step, o.updates_per_second, o.mean_residual, o.capped_steps,
                  error);
    json += line;
  }
  std::printf("\n%s]\n", json.c_str());
  return 0;
}
