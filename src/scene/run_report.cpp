#include "crush/scene/run_report.h"

#include <cstdio>
#include <map>

namespace crush::scene {
namespace {

std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", value);
  return text;
}

std::string kilonewtons(double newtons) {
  char text[32];
  std::snprintf(text, sizeof text, "%.2f kN", newtons / 1000.0);
  return text;
}

std::string percent(double fraction) {
  char text[32];
  std::snprintf(text, sizeof text, "%.0f%%", 100.0 * fraction);
  return text;
}

// The sample before the last one: where the measure stood before the final jump.
const Progress* sample_before_end(const Simulation& simulation) {
  const std::vector<Progress>& series = simulation.series();
  return series.size() >= 2 ? &series[series.size() - 2] : nullptr;
}

void add_overshoot(const SceneSpec& scene, const Simulation& simulation,
                   std::vector<std::string>& warnings) {
  const StopSpec& stop = scene.loading.stop;
  const Progress end = simulation.current();
  const std::string& reason = simulation.stop_reason();
  const double h0 = end.plate_height + end.plate_displacement;
  if (reason == "load" && stop.load) {
    // The load the stop compared: under force control the applied F(t), which moves by one
    // step's ramp, however the plate's contact force spikes in the last step.
    const double load = simulation.current_load();
    const double over = (load - *stop.load) / *stop.load;
    if (over > kStopTolerance) {
      std::string text = "loading.stop.load " + kilonewtons(*stop.load) + ": the run ended at " +
                         kilonewtons(load) + ", " + percent(over) +
                         " above the target (tolerance " + percent(kStopTolerance) + ")";
      if (const Progress* before = sample_before_end(simulation)) {
        text += "; the force rose from " + kilonewtons(before->plate_force) + " at step " +
                std::to_string(before->step) + " to it at step " + std::to_string(end.step);
      }
      warnings.push_back(text);
    }
  } else if (reason == "height" && stop.height && h0 > *stop.height) {
    const double over = (*stop.height - end.plate_height) / (h0 - *stop.height);
    if (over > kStopTolerance) {
      warnings.push_back("loading.stop.height " + number(*stop.height) + " m: the run ended at " +
                         number(end.plate_height) + " m, " + percent(over) +
                         " of the displacement to the target past it (tolerance " +
                         percent(kStopTolerance) + ")");
    }
  } else if (reason == "strain" && stop.strain && h0 > 0.0) {
    const double strain = end.plate_displacement / h0;
    const double over = (strain - *stop.strain) / *stop.strain;
    if (over > kStopTolerance) {
      warnings.push_back("loading.stop.strain " + number(*stop.strain) + ": the run ended at " +
                         number(strain) + ", " + percent(over) + " above the target (tolerance " +
                         percent(kStopTolerance) + ")");
    }
  }
}

struct Taken {
  std::string label;  // e.g. "psd load 20000 N"
  Progress at;
};

void add_coincident(const std::vector<Taken>& taken, std::vector<std::string>& warnings) {
  std::map<std::int64_t, std::vector<const Taken*>> by_step;
  for (const Taken& t : taken)
    by_step[t.at.step].push_back(&t);
  for (const auto& [step, group] : by_step) {
    if (group.size() < 2)
      continue;
    std::string labels;
    for (const Taken* t : group)
      labels += (labels.empty() ? "" : ", ") + t->label;
    warnings.push_back("the snapshots for " + labels + " were all taken in step " +
                       std::to_string(step) + " (h " + number(group.front()->at.plate_height) +
                       " m, F " + kilonewtons(group.front()->at.plate_force) +
                       "): one state under " + std::to_string(group.size()) + " targets");
  }
}

// A height snapshot whose target is at or above the initial plate height h + u_z was taken
// when loading started.
void add_heights_above_the_plate(const Simulation& simulation, std::vector<std::string>& warnings) {
  for (const PsdSnapshot& psd : simulation.psd_snapshots()) {
    const double initial_height = psd.at.plate_height + psd.at.plate_displacement;
    if (psd.trigger == "height" && psd.target >= initial_height) {
      warnings.push_back("outputs.psd_heights " + number(psd.target) +
                         " m: not below the initial plate height " + number(initial_height) +
                         " m; that snapshot was taken when loading started (h " +
                         number(psd.at.plate_height) + " m)");
    }
  }
}

}  // namespace

double stop_progress(const SceneSpec& scene, const Progress& p) {
  if (p.phase == Phase::kPreparation)
    return 0.0;
  if (p.phase == Phase::kDone)
    return 1.0;
  const StopSpec& stop = scene.loading.stop;
  double progress = 0.0;
  const double h0 = p.plate_height + p.plate_displacement;
  if (stop.strain && h0 > 0)
    progress = std::max(progress, p.plate_displacement / h0 / *stop.strain);
  if (stop.height && h0 > *stop.height)
    progress = std::max(progress, p.plate_displacement / (h0 - *stop.height));
  if (stop.load)
    progress = std::max(progress, p.plate_force / *stop.load);
  return std::clamp(progress, 0.0, 0.999);
}

std::vector<std::string> run_warnings(const SceneSpec& scene, const Simulation& simulation) {
  std::vector<std::string> warnings;
  add_overshoot(scene, simulation, warnings);
  std::vector<Taken> psds, networks;
  for (const PsdSnapshot& psd : simulation.psd_snapshots()) {
    psds.push_back(
        {"psd " + psd.trigger + " " + number(psd.target) + (psd.trigger == "height" ? " m" : " N"),
         psd.at});
  }
  for (const NetworkSnapshot& network : simulation.network_snapshots())
    networks.push_back({"network load " + number(network.target_load) + " N", network.at});
  add_coincident(psds, warnings);
  add_coincident(networks, warnings);
  add_heights_above_the_plate(simulation, warnings);
  return warnings;
}

}  // namespace crush::scene
