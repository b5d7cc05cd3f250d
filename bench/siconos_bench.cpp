// Solver alone against Siconos 4.4: the frictional contact problems Siconos dumped from one
// Moreau-Jean step of a settled pile (shared/peers/siconos/README.md), solved by crush's local
// solver in a contact-space Gauss-Seidel (tests/support/contact_space_nsgs.h) from the warm start
// Siconos used (.z0.npy), or cold (r = 0).
//
// Each case stops either at crush's rule (relative quadratic-mean impulse change <= 1e-4, checked
// every 5 sweeps, at most 1000) or at Siconos' rule (its relative natural-map error <= 1e-4,
// checked every sweep or every 5), or at Siconos 4.4's default rule (its light error, the
// impulse change, every sweep, confirmed by its natural-map error; contact_space_nsgs.h), and
// reports both criteria at the end. Counters:
//   contacts, sweeps, converged (0/1), crush_change, siconos_residual, newton_fallbacks,
//   contact_updates_per_s (sweeps x contacts over the solve's wall time).
// Siconos' figures (README): N50 warm 176 sweeps, 9.5 ms; N200 warm 668 sweeps, 170.6 ms.
//   ./build/bench/bench/siconos_bench --benchmark_repetitions=5
//     --benchmark_report_aggregates_only=true --benchmark_format=json > siconos.json
// The dumps are found in CRUSH_SICONOS_PROBLEM_DIR (compile definition, shared/ beside the
// repository), or in the directory given by --siconos_dir=PATH.
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "contact_space_nsgs.h"
#include "siconos_problem.h"

namespace {

using crush::testing::ContactSpaceSettings;
using crush::testing::ContactSpaceStats;
using crush::testing::SiconosProblem;
using crush::testing::StopRule;
using crush::testing::Vec3;

struct LoadedProblem {
  std::string name;
  SiconosProblem problem;
  std::vector<Vec3> warm_start;
};

void solve(benchmark::State& state, const LoadedProblem& loaded, bool warm,
           const ContactSpaceSettings& settings) {
  const std::vector<Vec3> start =
      warm ? loaded.warm_start : std::vector<Vec3>(loaded.warm_start.size(), Vec3::Zero());
  ContactSpaceStats stats;
  std::int64_t updates = 0;
  for (auto _ : state) {
    std::vector<Vec3> impulse = start;
    stats = crush::testing::solve_contact_space_nsgs(loaded.problem, impulse, settings);
    benchmark::DoNotOptimize(impulse.data());
    updates += stats.contact_updates;
  }
  if (stats.failed_contact >= 0)
    state.SkipWithError(("non-finite at contact " + std::to_string(stats.failed_contact)).c_str());
  state.counters["contacts"] = loaded.problem.contact_count;
  state.counters["sweeps"] = stats.sweeps;
  state.counters["converged"] = stats.converged;
  state.counters["crush_change"] = stats.change;
  state.counters["siconos_residual"] = stats.siconos_residual;
  state.counters["newton_fallbacks"] = static_cast<double>(stats.newton_fallbacks);
  state.counters["contact_updates_per_s"] =
      benchmark::Counter(static_cast<double>(updates), benchmark::Counter::kIsRate);
}

}  // namespace

int main(int argc, char** argv) {
  std::string directory = CRUSH_SICONOS_PROBLEM_DIR;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--siconos_dir=", 14) == 0)
      directory = argv[i] + 14;
  }
  std::vector<LoadedProblem> problems;
  for (const char* name : {"N50", "N200"}) {
    const std::string path = directory + "/fc_pile_" + name + ".dat";
    auto problem = crush::testing::read_siconos_problem(path);
    if (!problem) {
      std::fprintf(stderr, "%s\n", problem.error().message.c_str());
      return 1;
    }
    auto warm_start = crush::testing::read_impulses_npy(path + ".z0.npy", problem->contact_count);
    if (!warm_start) {
      std::fprintf(stderr, "%s\n", warm_start.error().message.c_str());
      return 1;
    }
    problems.push_back({name, std::move(*problem), std::move(*warm_start)});
  }

  struct Rule {
    const char* name;
    StopRule stop;
    int check_interval;
  };
  const Rule rules[] = {{"crush_rule", StopRule::kCrushImpulseChange, 5},
                        {"siconos_rule_every_sweep", StopRule::kSiconosResidual, 1},
                        {"siconos_rule_every_5", StopRule::kSiconosResidual, 5},
                        {"siconos_default_rule", StopRule::kSiconosDefault, 1}};
  for (const LoadedProblem& loaded : problems) {
    for (const bool warm : {true, false}) {
      if (!warm && loaded.name != "N200")
        continue;  // Siconos reports a cold start for N200 only
      for (const Rule& rule : rules) {
        ContactSpaceSettings settings;
        settings.stop = rule.stop;
        settings.solver.tolerance = 1e-4;
        settings.solver.max_sweeps = 1000;
        settings.solver.check_interval = rule.check_interval;
        const std::string name =
            "siconos/" + loaded.name + (warm ? "/warm/" : "/cold/") + rule.name;
        benchmark::RegisterBenchmark(name.c_str(),
                                     [&loaded, warm, settings](benchmark::State& state) {
                                       solve(state, loaded, warm, settings);
                                     })
            ->Unit(benchmark::kMillisecond)
            ->UseRealTime();
      }
    }
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
