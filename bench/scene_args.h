// The arguments every scene study and benchmark starts from: SCENE [realizations] ..., parsed
// and checked in one place (bench/scene_bench, scene_study, strength_margin).
#pragma once

#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>

#include "crush/scene/scene_spec.h"
#include "crush/scene/simulation.h"
#include "crush/scene_io/scene_file.h"

namespace crush::bench {

struct SceneArgs {
  scene::SceneSpec spec;
  int realizations = 1;
};

// argv[1] the scene file, argv[2] (optional) the realizations in [1, 10000]; on a bad argument
// prints `usage` or the error naming it on stderr and returns nothing (the caller exits 2).
inline std::optional<SceneArgs> scene_args(int argc, char** argv, const char* usage,
                                           int default_realizations) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s\n", usage);
    return std::nullopt;
  }
  SceneArgs args;
  args.realizations = argc > 2 ? std::atoi(argv[2]) : default_realizations;
  if (args.realizations < 1 || args.realizations > 10000) {
    std::fprintf(stderr, "realizations: must be in [1, 10000]\n");
    return std::nullopt;
  }
  Result<scene::SceneSpec> spec = scene::load_scene_file(argv[1]);
  if (!spec) {
    std::fprintf(stderr, "%s\n", spec.error().message.c_str());
    return std::nullopt;
  }
  args.spec = std::move(*spec);
  return args;
}

// Realization r of a study: the scene's seed plus r, as crushd's study does.
inline scene::SceneSpec realization(const scene::SceneSpec& spec, int r) {
  scene::SceneSpec scene = spec;
  scene.seed = spec.seed + static_cast<std::uint64_t>(r);
  return scene;
}

// The simulation of a realization, or nullptr with the reason printed on stderr (the caller
// exits 2).
inline std::unique_ptr<scene::Simulation> simulation_or_report(const scene::SceneSpec& scene) {
  Result<std::unique_ptr<scene::Simulation>> created = scene::Simulation::create(scene);
  if (!created) {
    std::fprintf(stderr, "%s\n", created.error().message.c_str());
    return nullptr;
  }
  return std::move(*created);
}

}  // namespace crush::bench
