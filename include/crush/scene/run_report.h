// What a run reports beyond its series, computed from the Simulation without changing it, the
// same for crushd run and the service:
//
// Progress by the stop condition: the largest of the fractions of the way to the scene's stop
// targets (strain, height, load), in [0, 1); 0 while preparing, 1 when done. The time limit
// and the policy limits are not counted (they are backstops, not the experiment's end).
//
// Warnings a scientist must be told about the results, one sentence each (crushd run prints
// them and writes them to summary.json; the service stores them on the Job):
//  - Overshoot. The stop condition is checked after each step, so the run ends past its target
//    by one step's change. Beyond kStopTolerance of the target (the load; the plate
//    displacement to the height or strain target) the actual end value is reported.
//  - Snapshots that coincide. Targets of outputs.psd_heights / psd_loads / network_loads that
//    were reached in the same step are one state recorded under several targets (the load
//    jumped past several of them in one step).
//  - A PSD height at or above the initial plate. Without container.plate_height the initial
//    plate height is known only when loading starts, and it differs between realizations (the
//    grain's shape and pose: 0.034 to 0.044 m for the paper's 5 cm grain over seeds 0 to 9).
//    Such a snapshot is taken when loading starts, at the actual initial height, and said so;
//    refusing it would fail some realizations of a study and not others.
#pragma once

#include <string>
#include <vector>

#include "crush/scene/simulation.h"

namespace crush::scene {

// Relative overshoot of a stop condition that is reported: 5 % of the target.
inline constexpr double kStopTolerance = 0.05;

double stop_progress(const SceneSpec& scene, const Progress& progress);

std::vector<std::string> run_warnings(const SceneSpec& scene, const Simulation& simulation);

}  // namespace crush::scene
