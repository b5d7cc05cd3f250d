#include "crush/scene/simulation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <new>

#include "crush/common/random.h"
#include "crush/geometry/grain_generator.h"
#include "crush/scene/units.h"

namespace crush::scene {
namespace {

using Vec3 = Eigen::Vector3d;

// 2: sweep-cap step count; 3: a Progress is written field by field, with its inertial number
// and stop reason. Version 2 checkpoints are still restored (a job interrupted by an older
// crushd resumes).
constexpr std::uint32_t kCheckpointVersion = 3;

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// A Progress as checkpoint version 2 stored it: the struct's bytes. Never change this layout.
struct ProgressV2 {
  std::int64_t step;
  Phase phase;
  double time, plate_displacement, plate_height, plate_force, plate_force_peak, fracture_area;
  int fragments, fragments_ever;
  double kinetic_energy;
  int contacts, sweeps;
  double residual, steps_per_second;
};

void put_progress(ByteWriter& out, const Progress& p) {
  out.put(p.step);
  out.put(p.phase);
  for (double value : {p.time, p.plate_displacement, p.plate_height, p.plate_force,
                       p.plate_force_peak, p.fracture_area, p.kinetic_energy, p.residual,
                       p.steps_per_second, p.inertial_number})
    out.put(value);
  for (int value : {p.fragments, p.fragments_ever, p.contacts, p.sweeps})
    out.put(value);
  out.put_string(p.stop_reason);
}

Progress get_progress(ByteReader& in, std::uint32_t version) {
  Progress p;
  if (version == 2) {
    const auto old = in.get<ProgressV2>();
    p.step = old.step;
    p.phase = old.phase;
    p.time = old.time;
    p.plate_displacement = old.plate_displacement;
    p.plate_height = old.plate_height;
    p.plate_force = old.plate_force;
    p.plate_force_peak = old.plate_force_peak;
    p.fracture_area = old.fracture_area;
    p.fragments = old.fragments;
    p.fragments_ever = old.fragments_ever;
    p.kinetic_energy = old.kinetic_energy;
    p.contacts = old.contacts;
    p.sweeps = old.sweeps;
    p.residual = old.residual;
    p.steps_per_second = old.steps_per_second;
    return p;  // no inertial number (NaN), no stop reason: version 2 did not record them
  }
  p.step = in.get<std::int64_t>();
  p.phase = in.get<Phase>();
  for (double* value : {&p.time, &p.plate_displacement, &p.plate_height, &p.plate_force,
                        &p.plate_force_peak, &p.fracture_area, &p.kinetic_energy, &p.residual,
                        &p.steps_per_second, &p.inertial_number})
    *value = in.get<double>();
  for (int* value : {&p.fragments, &p.fragments_ever, &p.contacts, &p.sweeps})
    *value = in.get<int>();
  p.stop_reason = in.get_string();
  return p;
}

void put_progress_vector(ByteWriter& out, const std::vector<Progress>& values) {
  out.put<std::uint64_t>(values.size());
  for (const Progress& p : values)
    put_progress(out, p);
}

std::vector<Progress> get_progress_vector(ByteReader& in, std::uint32_t version) {
  const auto count = in.get<std::uint64_t>();
  std::vector<Progress> values;
  // A corrupt count reads past the end, which stops the loop and fails the restore.
  for (std::uint64_t i = 0; in.ok() && i < count; ++i)
    values.push_back(get_progress(in, version));
  return values;
}

void put_psd(ByteWriter& out, const PsdSnapshot& psd) {
  out.put_string(psd.trigger);
  out.put(psd.target);
  put_progress(out, psd.at);
  out.put_vector(psd.diameters);
  out.put_vector(psd.volumes);
}

PsdSnapshot get_psd(ByteReader& in, std::uint32_t version) {
  PsdSnapshot psd;
  psd.trigger = in.get_string();
  psd.target = in.get<double>();
  psd.at = get_progress(in, version);
  psd.diameters = in.get_vector<double>();
  psd.volumes = in.get_vector<double>();
  return psd;
}

void put_network(ByteWriter& out, const NetworkSnapshot& network) {
  out.put(network.target_load);
  put_progress(out, network.at);
  out.put_vector(network.contacts);
  out.put_vector(network.diameters);
  out.put_vector(network.generations);
  out.put_vector(network.positions);
}

NetworkSnapshot get_network(ByteReader& in, std::uint32_t version) {
  NetworkSnapshot network;
  network.target_load = in.get<double>();
  network.at = get_progress(in, version);
  network.contacts = in.get_vector<NetworkSnapshot::Contact>();
  network.diameters = in.get_vector<double>();
  network.generations = in.get_vector<int>();
  network.positions = in.get_vector<double>();
  return network;
}

}  // namespace

const char* to_string(Phase phase) {
  switch (phase) {
    case Phase::kPreparation:
      return "preparation";
    case Phase::kLoading:
      return "loading";
    case Phase::kDone:
      return "done";
  }
  return "unknown";
}

Simulation::Simulation(SceneSpec scene) : scene_(std::move(scene)), plan_(plan(scene_)) {}

Result<std::unique_ptr<Simulation>> Simulation::create(const SceneSpec& scene,
                                                       const StopRequested& stop_requested) {
  if (Status valid = validate(scene); !valid)
    return valid.error();
  try {
    std::unique_ptr<Simulation> simulation(new Simulation(scene));
    if (Status built = simulation->build(stop_requested); !built)
      return built.error();
    return simulation;
  } catch (const std::bad_alloc&) {
    // The budgets should make this unreachable; if memory runs out anyway the job fails, the
    // process does not.
    return Error{ErrorCode::kResourceExhausted, "grains: out of memory while building the scene"};
  }
}

Status Simulation::build(const StopRequested& stop_requested) {
  const auto stopped = [&] { return stop_requested && stop_requested(); };
  const Error cancelled{ErrorCode::kFailedPrecondition, "cancelled while building the scene"};
  dynamics::WorldSettings settings;
  settings.gravity = Vec3(0.0, 0.0, -plan_.gravity / units::kAcceleration);
  settings.time_step = scene_.solver.time_step / units::kTime;
  settings.theta = scene_.solver.theta;
  settings.grain_friction = scene_.material.grain_friction;
  settings.wall_friction = scene_.material.wall_friction;
  settings.solver.tolerance = scene_.solver.tolerance;
  settings.solver.max_sweeps = scene_.solver.max_sweeps;
  settings.solver.relaxation = scene_.solver.relaxation;
  settings.solver.threads = scene_.solver.threads;
  settings.solver.acceleration =
      scene_.solver.acceleration == SolverAccelerationSpec::kNone
          ? dynamics::SolverAcceleration::kNone
          : dynamics::SolverAcceleration::kNonsmoothConjugateGradient;
  dynamics::Container container;
  const double radius = plan_.side_wall ? scene_.container.cylinder_radius / units::kLength : 0.0;
  if (plan_.side_wall)
    container.side_wall = collision::CylinderWall{0.0, 0.0, radius};
  world_ = std::make_unique<dynamics::World>(settings, container);

  const double density = scene_.material.density / units::kDensity;
  Rng rng(scene_.seed);
  std::vector<geometry::ConvexPolyhedron> shapes;  // body-centred, engine units
  const GrainsSpec& g = scene_.grains;
  if (!g.explicit_grains.empty()) {
    for (std::size_t i = 0; i < g.explicit_grains.size(); ++i) {
      if (stopped())
        return cancelled;
      std::vector<Vec3> points;
      const auto& xyz = g.explicit_grains[i];
      for (std::size_t k = 0; k + 2 < xyz.size(); k += 3) {
        points.emplace_back(xyz[k] / units::kLength, xyz[k + 1] / units::kLength,
                            xyz[k + 2] / units::kLength);
      }
      Result<geometry::ConvexPolyhedron> hull = geometry::ConvexPolyhedron::hull(points);
      if (!hull) {
        return Error::invalid_argument("grains.explicit_grains[" + std::to_string(i) +
                                       "]: " + hull.error().message);
      }
      Result<dynamics::Body> body = dynamics::make_grain(*hull, density);
      if (!body)
        return body.error();
      world_->add_body(std::move(body).value());  // placed where given
    }
  } else {
    const double a_max = g.radius * (1.0 + g.size_spread) / units::kLength;
    const double spacing = 2.3 * a_max;
    // Lattice sites in the order x, y, layer, up to the first g.count of them; validate() has
    // bounded the cells per layer (budget::kMaxPlacementCells).
    const auto wanted = static_cast<std::size_t>(g.count);
    std::vector<Vec3> sites;
    sites.reserve(wanted);
    const double extent = radius > 0.0 ? radius : 0.5 * spacing * std::ceil(std::sqrt(g.count));
    for (int layer = 0; sites.size() < wanted; ++layer) {
      const std::size_t before = sites.size();
      for (double x = -extent; x <= extent && sites.size() < wanted; x += spacing) {
        if (stopped())
          return cancelled;
        for (double y = -extent; y <= extent && sites.size() < wanted; y += spacing) {
          const bool inside = radius > 0.0 ? std::hypot(x, y) + 1.2 * a_max < radius
                                           : std::max(std::abs(x), std::abs(y)) <= extent;
          if (inside)
            sites.emplace_back(x, y, 1.2 * a_max + layer * spacing);
        }
      }
      if (sites.size() == before) {
        return Error::invalid_argument("container.cylinder_radius: too small for one grain");
      }
    }
    for (int i = 0; i < g.count; ++i) {
      if (stopped())
        return cancelled;
      const double a = g.radius * (1.0 + g.size_spread * rng.uniform(-1.0, 1.0)) / units::kLength;
      Result<geometry::ConvexPolyhedron> shape =
          geometry::random_ellipsoid_grain({a, g.ratio_b * a, g.ratio_c * a, g.vertex_count}, rng);
      if (!shape)
        return Error::invalid_argument("grains: " + shape.error().message);
      Eigen::Isometry3d orientation = Eigen::Isometry3d::Identity();
      orientation.linear() = geometry::random_rotation(rng).toRotationMatrix();
      Result<dynamics::Body> body = dynamics::make_grain(shape->transformed(orientation), density);
      if (!body)
        return body.error();
      body->position = sites[i];
      if (!plan_.deposition) {  // resting on its lowest vertex instead of falling
        double lowest = INFINITY;
        for (const auto& v : body->shape->polyhedron.vertices()) {
          lowest = std::min(lowest, (body->orientation * v).z());
        }
        body->position.z() = sites[i].z() - 1.2 * a_max - lowest + 1e-3 * a;
      }
      world_->add_body(std::move(body).value());
    }
  }

  if (plan_.fracture) {
    const fracture::FractureSettings fs = fracture_settings(scene_);
    fracture_ = std::make_unique<fracture::Fracture>(fs, *world_);
  }
  if (Status stepping = apply_stepping(phase_); !stepping)
    return stepping;
  psd_height_done_.assign(scene_.outputs.psd_heights.size(), 0);
  psd_load_done_.assign(scene_.outputs.psd_loads.size(), 0);
  network_done_.assign(scene_.outputs.network_loads.size(), 0);
  last_progress_wall_ = wall_seconds();
  return Status::Ok();
}

Status Simulation::apply_stepping(Phase phase) {
  const bool preparing = phase == Phase::kPreparation;
  const PreparationSpec& prep = scene_.preparation;
  const double time_step =
      preparing && prep.time_step ? *prep.time_step : scene_.solver.time_step;
  const double tolerance =
      preparing && prep.tolerance ? *prep.tolerance : scene_.solver.tolerance;
  const int max_sweeps = preparing && prep.max_sweeps ? *prep.max_sweeps : scene_.solver.max_sweeps;
  series_every_ = scene_.outputs.series_interval
                      ? std::max<std::int64_t>(
                            1, std::llround(*scene_.outputs.series_interval / time_step))
                      : 1000;
  return world_->set_stepping(time_step / units::kTime, tolerance, max_sweeps);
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

Result<Phase> Simulation::advance() {
  if (phase_ == Phase::kDone)
    return phase_;
  Result<dynamics::StepReport> report = world_->step();
  if (!report)
    return report.error();
  last_report_ = *report;
  cone_solves_ += report->solver.cone_solves;
  gravity_steps_ += report->gravity_bodies > 0;
  side_wall_tests_ += report->side_wall_tests;
  sweep_cap_steps_ += !report->solver.converged;
  plate_force_ = phase_ == Phase::kLoading ? -report->wall_force[dynamics::kTopPlate].z() : 0.0;
  if (phase_ == Phase::kPreparation) {
    // Relaxed once the kinetic energy has fallen below the threshold after the grains got
    // moving (a deposit starts at rest, so its first steps are not "relaxed").
    const double kinetic_energy = report->kinetic_energy * units::kEnergy;
    const double threshold = scene_.preparation.kinetic_energy_threshold;
    peak_kinetic_energy_ = std::max(peak_kinetic_energy_, kinetic_energy);
    const bool moved = !plan_.deposition || peak_kinetic_energy_ > 10.0 * threshold;
    const double elapsed = world_->time() * units::kTime;
    const bool relaxed = report->step >= 10 && moved && kinetic_energy < threshold;
    if (relaxed || elapsed >= scene_.preparation.max_time) {
      preparation_end_ = relaxed ? "relaxed" : "max_time";
      if (Status started = start_loading(); !started)
        return started.error();
    }
  } else {
    if (fracture_) {
      const double displacement = initial_plate_height_ - world_->top_plate_height();
      fracture_->apply(*world_,
                       {report->step, displacement * units::kLength, plate_force_ * units::kForce});
      ++fracture_passes_;
    }
    if (auto reason = stop_condition_met()) {
      stop_reason_ = *reason;
      phase_ = Phase::kDone;
    }
  }
  if (phase_ != Phase::kDone) {
    if (auto reason = policy_limit_reached()) {
      stop_reason_ = *reason;
      phase_ = Phase::kDone;
    }
  }
  if (Status within = check_budgets(*report); !within)
    return within.error();
  record_outputs(*report);
  return phase_;
}

StageCounts Simulation::stage_counts() const {
  StageCounts counts;
  counts.gravity_steps = gravity_steps_;
  counts.side_wall_tests = side_wall_tests_;
  counts.cone_solves = cone_solves_;
  counts.stress_evaluations = fracture_passes_;
  counts.psd_evaluations = static_cast<std::int64_t>(psd_snapshots_.size());
  counts.network_evaluations = static_cast<std::int64_t>(network_snapshots_.size());
  return counts;
}

std::optional<std::string> Simulation::policy_limit_reached() const {
  const StopSpec& stop = scene_.loading.stop;
  if (world_->step_count() >= stop.max_steps)
    return "max_steps";
  if (world_->time() * units::kTime >= stop.max_simulated_time)
    return "max_simulated_time";
  return std::nullopt;
}

Status Simulation::check_budgets(const dynamics::StepReport& report) const {
  const auto over = [](const char* what, std::int64_t value, std::int64_t limit,
                       const char* remedy) {
    return Error{ErrorCode::kResourceExhausted, std::string(what) + ": " + std::to_string(value) +
                                                    " exceeds the budget of " +
                                                    std::to_string(limit) + " (" + remedy + ")"};
  };
  const auto bodies = static_cast<std::int64_t>(world_->bodies().size());
  if (bodies > budget::kMaxBodies) {
    return over("grains in the simulation", bodies, budget::kMaxBodies,
                "fracture.min_diameter and fracture.generation_limit bound the fragments");
  }
  const auto records = fracture_ ? static_cast<std::int64_t>(fracture_->records().size()) : 0;
  if (records > budget::kMaxFragmentRecords) {
    return over("fragment records", records, budget::kMaxFragmentRecords,
                "fracture.min_diameter and fracture.generation_limit bound the fragments");
  }
  if (report.contact_count > budget::kMaxContacts) {
    return over("contacts in one step", report.contact_count, budget::kMaxContacts,
                "fewer grains or fragments");
  }
  const auto samples = static_cast<std::int64_t>(series_.size());
  if (samples > budget::kMaxSeriesSamples) {
    return over("series samples", samples, budget::kMaxSeriesSamples,
                "raise outputs.series_interval or lower loading.stop.max_steps");
  }
  return Status::Ok();
}

std::optional<std::string> Simulation::stop_condition_met() const {
  const StopSpec& stop = scene_.loading.stop;
  const double height = world_->top_plate_height() * units::kLength;
  const double displacement = (initial_plate_height_ - world_->top_plate_height()) * units::kLength;
  if (stop.height && height <= *stop.height)
    return "height";
  if (stop.load && plate_force_ * units::kForce >= *stop.load)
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

Progress Simulation::current() const {
  Progress p;
  p.step = world_->step_count();
  p.phase = phase_;
  p.time = world_->time() * units::kTime;
  if (phase_ != Phase::kPreparation && !preparation_end_.empty()) {  // the plate is placed
    p.plate_height = world_->top_plate_height() * units::kLength;
    p.plate_displacement = (initial_plate_height_ - world_->top_plate_height()) * units::kLength;
    p.plate_force = plate_force_ * units::kForce;
  }
  p.fracture_area = fracture_ ? fracture_->fracture_area() * units::kLength * units::kLength : 0.0;
  p.fragments = static_cast<int>(world_->bodies().size());
  p.fragments_ever = fracture_ ? static_cast<int>(fracture_->records().size()) : p.fragments;
  p.kinetic_energy = last_report_.kinetic_energy * units::kEnergy;
  p.contacts = last_report_.contact_count;
  p.sweeps = last_report_.solver.sweeps;
  p.residual = last_report_.solver.residual;
  p.inertial_number = current_inertial_number();
  if (phase_ == Phase::kDone)
    p.stop_reason = stop_reason_;
  return p;
}

double Simulation::current_inertial_number() const {
  if (phase_ == Phase::kPreparation || preparation_end_.empty() || world_->bodies().empty())
    return std::numeric_limits<double>::quiet_NaN();  // no plate yet, or nothing to press
  double diameters = 0.0;
  for (const dynamics::Body& b : world_->bodies())
    diameters += b.shape->diameter;
  const double mean_diameter =
      diameters / static_cast<double>(world_->bodies().size()) * units::kLength;
  return inertial_number(std::abs(world_->top_plate_velocity()) * units::kVelocity,
                         world_->top_plate_height() * units::kLength, plate_force_ * units::kForce,
                         mean_diameter, scene_.material.density, scene_.container.cylinder_radius);
}

double inertial_number(double plate_speed, double plate_height, double plate_force,
                       double mean_diameter, double density, double cylinder_radius) {
  const double undefined = std::numeric_limits<double>::quiet_NaN();
  // Written as !(x > 0) so that a NaN argument is undefined too.
  if (!(plate_force > 0.0) || !(plate_height > 0.0) || !(cylinder_radius > 0.0) ||
      !(mean_diameter > 0.0) || !(density > 0.0) || !(plate_speed >= 0.0))
    return undefined;
  const double axial_stress = plate_force / (M_PI * cylinder_radius * cylinder_radius);  // Pa
  const double strain_rate = plate_speed / plate_height;                                 // 1/s
  const double value = strain_rate * mean_diameter * std::sqrt(density / axial_stress);
  return std::isfinite(value) ? value : undefined;
}

void Simulation::record_outputs(const dynamics::StepReport& report) {
  peak_force_since_sample_ = std::max(peak_force_since_sample_, plate_force_ * units::kForce);
  if (report.step % series_every_ == 0 || phase_ == Phase::kDone) {
    Progress p = current();
    p.plate_force_peak = peak_force_since_sample_;
    peak_force_since_sample_ = 0.0;
    const double now = wall_seconds();
    const auto steps = world_->step_count() - last_progress_step_;
    p.steps_per_second =
        now > last_progress_wall_ ? static_cast<double>(steps) / (now - last_progress_wall_) : 0.0;
    last_progress_wall_ = now;
    last_progress_step_ = world_->step_count();
    series_.push_back(p);
  }
  if (phase_ == Phase::kPreparation || preparation_end_.empty())
    return;  // no top plate yet
  const double height = world_->top_plate_height() * units::kLength;
  const double load = plate_force_ * units::kForce;
  if (plan_.psd)
    record_psd(height, load);
  if (plan_.network)
    record_networks(load);
}

void Simulation::record_psd(double height, double load) {
  for (std::size_t k = 0; k < psd_height_done_.size(); ++k) {
    if (!psd_height_done_[k] && height <= scene_.outputs.psd_heights[k]) {
      psd_height_done_[k] = 1;
      psd_snapshots_.push_back(psd_now("height", scene_.outputs.psd_heights[k]));
    }
  }
  for (std::size_t k = 0; k < psd_load_done_.size(); ++k) {
    if (!psd_load_done_[k] && load >= scene_.outputs.psd_loads[k]) {
      psd_load_done_[k] = 1;
      psd_snapshots_.push_back(psd_now("load", scene_.outputs.psd_loads[k]));
    }
  }
}

void Simulation::record_networks(double load) {
  for (std::size_t k = 0; k < network_done_.size(); ++k) {
    if (!network_done_[k] && load >= scene_.outputs.network_loads[k]) {
      network_done_[k] = 1;
      network_snapshots_.push_back(network_now(scene_.outputs.network_loads[k]));
    }
  }
}

PsdSnapshot Simulation::psd_now(const std::string& trigger, double target) const {
  PsdSnapshot psd;
  psd.trigger = trigger;
  psd.target = target;
  psd.at = current();
  const double l3 = units::kLength * units::kLength * units::kLength;
  if (fracture_) {
    for (const fracture::FragmentRecord& r : fracture_->records()) {
      if (r.death == fracture::DeathReason::kSplit)
        continue;  // its children are counted
      psd.diameters.push_back(r.diameter * units::kLength);
      psd.volumes.push_back(r.volume * l3);
    }
  } else {
    for (const dynamics::Body& b : world_->bodies()) {
      psd.diameters.push_back(b.shape->diameter * units::kLength);
      psd.volumes.push_back(b.shape->volume * l3);
    }
  }
  return psd;
}

NetworkSnapshot Simulation::network_now(double target_load) const {
  NetworkSnapshot network;
  network.target_load = target_load;
  network.at = current();
  const double inverse_step = 1.0 / world_->settings().time_step;
  for (const dynamics::ContactRecord& c : world_->contacts()) {
    if (c.body_a < 0)
      continue;
    const double normal_force = c.impulse.dot(c.normal) * inverse_step * units::kForce;
    if (normal_force <= 0.0)
      continue;
    network.contacts.push_back(
        {c.body_a, c.body_b, {c.normal.x(), c.normal.y(), c.normal.z()}, normal_force});
  }
  for (const dynamics::Body& b : world_->bodies()) {
    network.diameters.push_back(b.shape->diameter * units::kLength);
    network.generations.push_back(fracture_ ? fracture_->record_of(b.id).generation : 0);
    for (int k = 0; k < 3; ++k)
      network.positions.push_back(b.position[k] * units::kLength);
  }
  return network;
}

Result<RunSummary> Simulation::run(const ProgressCallback& progress,
                                   const std::atomic<bool>* cancel) {
  std::size_t reported = series_.size();
  while (phase_ != Phase::kDone) {
    if (cancel && cancel->load(std::memory_order_relaxed)) {
      return RunSummary{current(), "cancelled", true};
    }
    Result<Phase> phase = advance();
    if (!phase)
      return phase.error();
    if (progress) {
      for (; reported < series_.size(); ++reported)
        progress(series_[reported]);
    }
  }
  return RunSummary{current(), stop_reason_, false};
}

std::vector<fracture::FragmentRecord> Simulation::fragment_table() const {
  std::vector<fracture::FragmentRecord> table;
  if (!fracture_)
    return table;
  const double l3 = units::kLength * units::kLength * units::kLength;
  for (fracture::FragmentRecord r : fracture_->records()) {
    r.diameter *= units::kLength;
    r.volume *= l3;
    table.push_back(r);
  }
  return table;
}

std::uint64_t Simulation::state_hash() const {
  std::uint64_t hash = world_->state_hash();
  if (fracture_) {
    const double area = fracture_->fracture_area();
    std::uint64_t bits = 0;
    std::memcpy(&bits, &area, sizeof bits);
    hash ^= bits + 0x9e3779b97f4a7c15ULL + (hash << 6) + (hash >> 2);
    hash ^= fracture_->records().size() * 0x100000001b3ULL;
  }
  return hash;
}

std::vector<std::uint8_t> Simulation::checkpoint() const {
  ByteWriter out;
  out.put(kCheckpointVersion);
  out.put(phase_);
  out.put(loading_start_time_);
  out.put(initial_plate_height_);
  out.put(plate_force_);
  out.put(fracture_passes_);
  out.put(peak_kinetic_energy_);
  out.put(peak_force_since_sample_);
  out.put(cone_solves_);
  out.put(sweep_cap_steps_);
  out.put_vector(psd_height_done_);
  out.put_vector(psd_load_done_);
  out.put_vector(network_done_);
  out.put_string(stop_reason_);
  out.put_string(preparation_end_);
  world_->save(out);
  out.put<std::uint8_t>(fracture_ != nullptr);
  if (fracture_)
    fracture_->save(out);
  put_progress_vector(out, series_);
  out.put<std::uint64_t>(psd_snapshots_.size());
  for (const PsdSnapshot& psd : psd_snapshots_)
    put_psd(out, psd);
  out.put<std::uint64_t>(network_snapshots_.size());
  for (const NetworkSnapshot& network : network_snapshots_)
    put_network(out, network);
  return out.take();
}

Status Simulation::restore(const std::vector<std::uint8_t>& bytes) {
  ByteReader in(bytes);
  const auto version = in.get<std::uint32_t>();
  if (version != kCheckpointVersion && version != 2) {
    return Error::invalid_argument("checkpoint: unknown version " + std::to_string(version));
  }
  const auto phase = in.get<Phase>();
  const double loading_start = in.get<double>();
  const double initial_height = in.get<double>();
  const double plate_force = in.get<double>();
  const auto passes = in.get<std::int64_t>();
  const double peak_kinetic_energy = in.get<double>();
  const double peak_force = in.get<double>();
  const auto cone_solves = in.get<std::int64_t>();
  const auto sweep_cap_steps = in.get<std::int64_t>();
  auto height_done = in.get_vector<std::uint8_t>();
  auto load_done = in.get_vector<std::uint8_t>();
  auto network_done = in.get_vector<std::uint8_t>();
  std::string stop_reason = in.get_string();
  std::string preparation_end = in.get_string();
  if (!in.ok() || height_done.size() != psd_height_done_.size() ||
      load_done.size() != psd_load_done_.size() || network_done.size() != network_done_.size()) {
    return Error::invalid_argument("checkpoint: does not belong to this scene");
  }
  // The phase's stepping before the world's state, so that its warm starts, saved at the
  // phase's step, are not rescaled.
  if (Status stepping = apply_stepping(phase); !stepping)
    return stepping;
  if (Status world_ok = world_->restore(in); !world_ok)
    return world_ok;
  const bool has_fracture = in.get<std::uint8_t>() != 0;
  if (has_fracture != (fracture_ != nullptr)) {
    return Error::invalid_argument("checkpoint: fracture stage does not match the scene");
  }
  if (fracture_) {
    if (Status fracture_ok = fracture_->restore(in); !fracture_ok)
      return fracture_ok;
  }
  std::vector<Progress> series = get_progress_vector(in, version);
  const auto psd_count = in.get<std::uint64_t>();
  if (!in.ok() || psd_count > 1'000'000)
    return Error::invalid_argument("checkpoint: truncated");
  std::vector<PsdSnapshot> psds;
  for (std::uint64_t i = 0; i < psd_count; ++i)
    psds.push_back(get_psd(in, version));
  const auto network_count = in.get<std::uint64_t>();
  if (!in.ok() || network_count > 1'000'000)
    return Error::invalid_argument("checkpoint: truncated");
  std::vector<NetworkSnapshot> networks;
  for (std::uint64_t i = 0; i < network_count; ++i)
    networks.push_back(get_network(in, version));
  if (!in.ok() || !in.at_end())
    return Error::invalid_argument("checkpoint: truncated or corrupt");
  phase_ = phase;
  loading_start_time_ = loading_start;
  initial_plate_height_ = initial_height;
  plate_force_ = plate_force;
  fracture_passes_ = passes;
  peak_kinetic_energy_ = peak_kinetic_energy;
  peak_force_since_sample_ = peak_force;
  cone_solves_ = cone_solves;
  sweep_cap_steps_ = sweep_cap_steps;
  psd_height_done_ = std::move(height_done);
  psd_load_done_ = std::move(load_done);
  network_done_ = std::move(network_done);
  stop_reason_ = std::move(stop_reason);
  preparation_end_ = std::move(preparation_end);
  series_ = std::move(series);
  psd_snapshots_ = std::move(psds);
  network_snapshots_ = std::move(networks);
  last_progress_step_ = world_->step_count();
  return Status::Ok();
}

}  // namespace crush::scene
