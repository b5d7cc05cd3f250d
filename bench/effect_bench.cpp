// What each effect of the stage plan (crush/scene/stage_plan.h) costs: the same scene run with
// everything the scene asks for, then with one effect switched off at a time. Each
// configuration runs through its preparation and then `loading_steps` steps of loading, and
// reports the wall time per step of each phase, and where the loading steps' time goes: the
// world's stages (detection, wall contacts, solve, the rest of the step) and what the run loop
// adds (fracture, outputs). Switching an effect off changes the run itself too (without gravity
// nothing settles, without fracture nothing breaks), and the table says so through the contacts
// and pieces per step.
// Each configuration runs `repeats` times and keeps its fastest run (the runs are identical:
// the same steps, contacts and solves), so that another process on the machine inflates no
// figure. A configuration whose counts equal the first one's ran the same physics, and its
// time differs only by what it skipped.
//   ./build/bench/bench/effect_bench [SCENE=scenes/quick/packed_bed.json] [loading_steps=4000]
//                                    [repeats=3]
// Prints a Markdown table, then one JSON object per configuration.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <vector>

#include "crush/scene_io/scene_file.h"
#include "crush/scene/simulation.h"
#include "crush/scene/stage_plan.h"

using namespace crush;

namespace {

struct Configuration {
  std::string name;
  std::function<void(scene::SceneSpec&)> change;
};

struct Outcome {
  std::string stages;
  std::int64_t preparation_steps = 0, loading_steps = 0;
  double preparation_s = 0.0, loading_s = 0.0;
  dynamics::StageTimes world;  // summed over the loading steps
  double contacts = 0.0, pieces = 0.0;  // per loading step
  scene::StageCounts counts;
};

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

Outcome run(const scene::SceneSpec& spec, int loading_steps) {
  Result<std::unique_ptr<scene::Simulation>> created = scene::Simulation::create(spec);
  if (!created) {
    std::fprintf(stderr, "%s\n", created.error().message.c_str());
    std::exit(2);
  }
  scene::Simulation& sim = **created;
  Outcome outcome;
  outcome.stages = scene::describe_line(sim.stage_plan());
  const auto advance = [&] {
    if (Result<scene::Phase> phase = sim.advance(); !phase) {
      std::fprintf(stderr, "%s\n", phase.error().message.c_str());
      std::exit(1);
    }
  };
  auto start = std::chrono::steady_clock::now();
  while (sim.phase() == scene::Phase::kPreparation) {
    advance();
    ++outcome.preparation_steps;
  }
  outcome.preparation_s = seconds_since(start);
  start = std::chrono::steady_clock::now();
  while (sim.phase() == scene::Phase::kLoading && outcome.loading_steps < loading_steps) {
    advance();
    ++outcome.loading_steps;
    outcome.world += sim.last_report().times;
    outcome.contacts += sim.last_report().contact_count;
    outcome.pieces += static_cast<double>(sim.world().bodies().size());
  }
  outcome.loading_s = seconds_since(start);
  const double steps = static_cast<double>(std::max<std::int64_t>(outcome.loading_steps, 1));
  outcome.contacts /= steps;
  outcome.pieces /= steps;
  outcome.counts = sim.stage_counts();
  return outcome;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string path = argc > 1 ? argv[1] : "scenes/quick/packed_bed.json";
  const int loading_steps = argc > 2 ? std::atoi(argv[2]) : 4000;
  const int repeats = argc > 3 ? std::atoi(argv[3]) : 3;
  if (loading_steps < 1 || repeats < 1) {
    std::fprintf(stderr, "loading_steps and repeats: must be at least 1\n");
    return 2;
  }
  Result<scene::SceneSpec> spec = scene::load_scene_file(path);
  if (!spec) {
    std::fprintf(stderr, "%s\n", spec.error().message.c_str());
    return 2;
  }
  const std::vector<Configuration> configurations = {
      {"everything the scene asks for", [](scene::SceneSpec&) {}},
      {"gravity off", [](scene::SceneSpec& s) { s.gravity = 0.0; }},
      {"side wall off", [](scene::SceneSpec& s) { s.container.cylinder_radius = 0.0; }},
      {"friction off",
       [](scene::SceneSpec& s) { s.material.grain_friction = s.material.wall_friction = 0.0; }},
      {"fracture off", [](scene::SceneSpec& s) { s.fracture.reset(); }},
      {"outputs off", [](scene::SceneSpec& s) { s.outputs = scene::OutputsSpec{}; }},
  };
  std::printf("| configuration | preparation: steps, ms/step | loading: steps, ms/step | "
              "detection | solve | rest of the step | fracture and outputs | contacts, pieces "
              "per step | stress evaluations, cone solves |\n");
  std::printf("| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
  std::vector<std::string> json;
  for (const Configuration& configuration : configurations) {
    scene::SceneSpec changed = *spec;
    configuration.change(changed);
    Outcome o = run(changed, loading_steps);
    for (int r = 1; r < repeats; ++r) {
      Outcome again = run(changed, loading_steps);
      if (again.loading_s + again.preparation_s < o.loading_s + o.preparation_s)
        o = again;
    }
    const double per_step = 1e3 / static_cast<double>(std::max<std::int64_t>(o.loading_steps, 1));
    const double prep_ms =
        1e3 * o.preparation_s / static_cast<double>(std::max<std::int64_t>(o.preparation_steps, 1));
    const double world_total = o.world.total();
    const double rest = o.world.total() - o.world.detection() - o.world.solve_contacts;
    const double run_loop = o.loading_s - world_total;
    std::printf("| %s | %lld, %.3f | %lld, %.3f | %.3f | %.3f | %.3f | %.3f | %.0f, %.0f | %lld, %lld |\n",
                configuration.name.c_str(), static_cast<long long>(o.preparation_steps), prep_ms,
                static_cast<long long>(o.loading_steps), o.loading_s * per_step,
                o.world.detection() * per_step, o.world.solve_contacts * per_step, rest * per_step,
                run_loop * per_step, o.contacts, o.pieces,
                static_cast<long long>(o.counts.stress_evaluations),
                static_cast<long long>(o.counts.cone_solves));
    char line[1024];
    std::snprintf(
        line, sizeof line,
        "{\"configuration\": \"%s\", \"stages\": \"%s\", \"preparation_steps\": %lld, "
        "\"preparation_s\": %.4f, \"loading_steps\": %lld, \"loading_s\": %.4f, "
        "\"detection_s\": %.4f, \"wall_contacts_s\": %.4f, \"solve_s\": %.4f, "
        "\"run_loop_s\": %.4f, \"contacts_per_step\": %.1f, \"pieces_per_step\": %.1f, "
        "\"gravity_steps\": %lld, \"side_wall_tests\": %lld, \"cone_solves\": %lld, "
        "\"stress_evaluations\": %lld, \"psd_evaluations\": %lld, \"network_evaluations\": %lld}",
        configuration.name.c_str(), o.stages.c_str(), static_cast<long long>(o.preparation_steps),
        o.preparation_s, static_cast<long long>(o.loading_steps), o.loading_s, o.world.detection(),
        o.world.wall_contacts, o.world.solve_contacts, run_loop, o.contacts, o.pieces,
        static_cast<long long>(o.counts.gravity_steps),
        static_cast<long long>(o.counts.side_wall_tests),
        static_cast<long long>(o.counts.cone_solves),
        static_cast<long long>(o.counts.stress_evaluations),
        static_cast<long long>(o.counts.psd_evaluations),
        static_cast<long long>(o.counts.network_evaluations));
    json.push_back(line);
    std::fflush(stdout);
  }
  for (const std::string& line : json)
    std::printf("%s\n", line.c_str());
  return 0;
}
