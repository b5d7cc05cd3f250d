#include "run_command.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <ostream>
#include <unistd.h>

#include "crush/scene/scene_file.h"
#include "crush/scene/simulation.h"
#include "run_outputs.h"

namespace crush::server {

int run_scene(const RunOptions& options, std::ostream& out, std::ostream& err) {
  Result<scene::SceneSpec> spec = scene::load_scene_file(options.scene_path);
  if (!spec) {
    err << "crushd run: " << spec.error().message << '\n';
    return 2;
  }
  if (options.seed)
    spec->seed = *options.seed;
  Result<std::unique_ptr<scene::Simulation>> simulation = scene::Simulation::create(*spec);
  if (!simulation) {
    err << "crushd run: " << simulation.error().message << '\n';
    return 2;
  }
  std::error_code ec;
  std::filesystem::create_directories(options.out_dir, ec);
  if (ec) {
    err << "crushd run: --out: cannot create " << options.out_dir << ": " << ec.message() << '\n';
    return 2;
  }
  out << "crushd run: " << (spec->name.empty() ? options.scene_path : spec->name) << '\n';
  auto& sim = **simulation;
  const bool draw_bar = options.progress_bar && isatty(STDERR_FILENO) != 0;
  const auto progress = [&](const scene::Progress& p) {
    if (!draw_bar)
      return;
    err << '\r' << std::setw(11) << scene::to_string(p.phase) << "  t " << std::fixed
        << std::setprecision(3) << p.time << " s  u_z " << std::setprecision(2)
        << 100.0 * p.plate_displacement << " cm  F " << std::setprecision(2)
        << p.plate_force / 1000.0 << " kN  A " << std::setprecision(1) << 1e4 * p.fracture_area
        << " cm2  fragments " << p.fragments << "  " << std::setprecision(0) << p.steps_per_second
        << " steps/s   " << std::flush;
  };
  Result<scene::RunSummary> summary = sim.run(progress);
  if (draw_bar)
    err << '\n';
  if (!summary) {
    err << "crushd run: " << summary.error().message << '\n';
    return 1;
  }
  Status written = write_run_outputs(sim, *spec, options.out_dir, options.plots, out);
  if (!written) {
    err << "crushd run: " << written.error().message << '\n';
    return 1;
  }
  const scene::Progress& last = summary->final_state;
  out << "stopped by " << summary->stop_reason << " after " << last.step << " steps: u_z "
      << 100.0 * last.plate_displacement << " cm, F " << last.plate_force / 1000.0 << " kN, "
      << last.fragments << " fragments (" << last.fragments_ever << " ever), A "
      << 1e4 * last.fracture_area << " cm2\noutputs in " << options.out_dir << '\n';
  return 0;
}

}  // namespace crush::server
