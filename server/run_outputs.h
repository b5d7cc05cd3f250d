// Files a local run leaves behind: series.csv, psd.csv, fragments.csv, networks.csv,
// summary.json and, when gnuplot is installed, force_area.png and psd.png.
#pragma once

#include <iosfwd>
#include <string>

#include "crush/common/result.h"
#include "crush/scene/simulation.h"

namespace crush::server {

// `stop_reason` is the run's (RunSummary::stop_reason); "interrupted" (SIGINT or SIGTERM on a
// local run) writes everything so far and marks summary.json "interrupted": true.
Status write_run_outputs(const scene::Simulation& simulation, const scene::SceneSpec& spec,
                         const std::string& out_dir, bool plots, std::ostream& log,
                         const std::string& stop_reason);

}  // namespace crush::server
