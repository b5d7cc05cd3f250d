// `crushd run SCENE --out DIR`: runs one scene locally, without the service, with a progress
// bar, and writes its outputs (CSV, JSON, PNG plots) into DIR.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <optional>
#include <string>

namespace crush::server {

struct RunOptions {
  std::string scene_path;
  std::string out_dir;
  std::optional<std::uint64_t> seed;  // overrides the scene's seed
  bool plots = true;                  // draw PNGs with gnuplot when it is installed
  bool progress_bar = true;
};

// Returns the process exit code: 0 done, 2 bad scene or arguments, 1 the run failed.
int run_scene(const RunOptions& options, std::ostream& out, std::ostream& err);

}  // namespace crush::server
