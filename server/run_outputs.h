// Files a local run leaves behind: series.csv, psd.csv, fragments.csv, networks.csv,
// summary.json and, when gnuplot is installed, force_area.png and psd.png.
#pragma once

#include <iosfwd>
#include <string>

#include "crush/common/result.h"
#include "crush/scene/simulation.h"

namespace crush::server {

Status write_run_outputs(const scene::Simulation& simulation, const scene::SceneSpec& spec,
                         const std::string& out_dir, bool plots, std::ostream& log);

}  // namespace crush::server
