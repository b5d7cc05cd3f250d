// The run loop's phases: preparation's end and the start of loading, the fracture stage while
// loading, the scene's stop conditions and the policy limits that end every run.
#include <algorithm>
#include <optional>
#include <string>

#include "crush/scene/simulation.h"
#include "crush/scene/units.h"

namespace crush::scene {

// Relaxed once the kinetic energy has fallen below the threshold after the grains got moving
// (a deposit starts at rest, so its first steps are not "relaxed"), or at preparation.max_time;
// then the top plate is placed and loading begins.
Status Simulation::end_preparation_when_settled(const dynamics::StepReport& report) {
  const double kinetic_energy = report.kinetic_energy * units::kEnergy;
  const double threshold = scene_.preparation.kinetic_energy_threshold;
  peak_kinetic_energy_ = std::max(peak_kinetic_energy_, kinetic_energy);
  const bool moved = !plan_.deposition || peak_kinetic_energy_ > 10.0 * threshold;
  const double elapsed = world_->time() * units::kTime;
  const bool relaxed = report.step >= 10 && moved && kinetic_energy < threshold;
  if (!relaxed && elapsed < scene_.preparation.max_time)
    return Status::Ok();
  preparation_end_ = relaxed ? "relaxed" : "max_time";
  return start_loading();
}

// The fracture stage (if the plan has one) at the state after the step.
void Simulation::apply_fracture(std::int64_t step) {
  if (!plan_.fracture)
    return;
  const double displacement = initial_plate_height_ - world_->top_plate_height();
  fracture_->apply(*world_, {step, displacement * units::kLength, load() * units::kForce});
  ++fracture_passes_;
}

Status Simulation::start_loading() {
  const double a_max = scene_.grains.radius * (1.0 + scene_.grains.size_spread) / units::kLength;
  const double bed_top = world_->highest_grain_point();
  double height = bed_top + 0.01 * a_max;
  if (scene_.container.plate_height) {
    height = *scene_.container.plate_height / units::kLength;
    if (height < bed_top) {
      return Error::invalid_argument("container.plate_height: below the top of the prepared bed (" +
                                     std::to_string(bed_top * units::kLength) + " m)");
    }
  }
  // The documented range that needs the prepared bed (with container.plate_height given,
  // validate() has checked it already). outputs.psd_heights at or above the initial plate are
  // taken at once and reported by run_warnings (run_report.h): that height differs between the
  // realizations of a study, so refusing them would fail some realizations and not others.
  const double initial_height = height * units::kLength;
  if (scene_.loading.stop.height && *scene_.loading.stop.height >= initial_height) {
    return Error::invalid_argument("loading.stop.height: must be below the initial plate height (" +
                                   std::to_string(initial_height) + " m), got " +
                                   std::to_string(*scene_.loading.stop.height));
  }
  dynamics::TopPlate plate;
  plate.height = height;
  plate.mass = scene_.loading.plate_mass / units::kMass;
  if (scene_.loading.mode == LoadMode::kDisplacement) {
    plate.mode = dynamics::TopPlateMode::kDriven;
    plate.velocity = -scene_.loading.rate / units::kVelocity;
    plate.machine_stiffness = scene_.loading.machine_stiffness / units::kStiffness;
  } else {
    plate.mode = dynamics::TopPlateMode::kForce;
    plate.force_rate = scene_.loading.rate / units::kForceRate;
  }
  if (Status placed = world_->place_top_plate(plate); !placed)
    return placed;
  initial_plate_height_ = height;
  loading_start_time_ = world_->time();
  phase_ = Phase::kLoading;
  return apply_stepping(phase_);
}

// One step of the current phase, as a table of contents: the world's step, then the phase's
// work (phases.cpp: preparation's end, fracture and the stop conditions while loading), the
// policy limits and budgets, and the outputs.
std::optional<std::string> Simulation::policy_limit_reached() const {
  const StopSpec& stop = scene_.loading.stop;
  if (world_->step_count() >= stop.max_steps)
    return "max_steps";
  if (world_->time() * units::kTime >= stop.max_simulated_time)
    return "max_simulated_time";
  return std::nullopt;
}

std::optional<std::string> Simulation::stop_condition_met() const {
  const StopSpec& stop = scene_.loading.stop;
  const double height = world_->top_plate_height() * units::kLength;
  const double displacement = (initial_plate_height_ - world_->top_plate_height()) * units::kLength;
  if (stop.height && height <= *stop.height)
    return "height";
  if (stop.load && load() * units::kForce >= *stop.load)
    return "load";
  if (stop.strain && displacement / (initial_plate_height_ * units::kLength) >= *stop.strain) {
    return "strain";
  }
  if (stop.time && (world_->time() - loading_start_time_) * units::kTime >= *stop.time)
    return "time";
  // The physical ends: nothing left to load, or the plate met the bottom plate (a kinematic
  // plate passes through grains; a force-driven one falls once every fragment has left).
  if (world_->bodies().empty())
    return "no_grains";
  if (height <= 0.0)
    return "plate_at_bottom";
  return std::nullopt;
}

}  // namespace crush::scene
