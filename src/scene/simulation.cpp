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

// Steps between two memory estimates (check_budgets).
constexpr std::int64_t kMemoryCheckInterval = 64;

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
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

Result<Phase> Simulation::advance() {
  if (phase_ == Phase::kDone)
    return phase_;
  Result<dynamics::StepReport> report = world_->step();
  if (!report)
    return report.error();
  count_step(*report);
  if (phase_ == Phase::kPreparation) {
    if (Status ended = end_preparation_when_settled(*report); !ended)
      return ended.error();
  } else {
    // The step's contacts name the bodies as they stood before this step's splits, so a network
    // snapshot, which pairs the two, is taken before fracture changes the bodies.
    if (plan_.network)
      record_networks(load() * units::kForce);
    apply_fracture(report->step);
    end_run_if(stop_condition_met());
  }
  if (phase_ != Phase::kDone)
    end_run_if(policy_limit_reached());
  if (Status within = check_budgets(*report); !within)
    return within.error();
  record_outputs(*report);
  return phase_;
}

void Simulation::count_step(const dynamics::StepReport& report) {
  last_report_ = report;
  cone_solves_ += report.solver.cone_solves;
  sweep_cap_steps_ += !report.solver.converged;
  gravity_steps_ += report.gravity_bodies > 0;
  side_wall_tests_ += report.side_wall_tests;
  plate_force_ = phase_ == Phase::kLoading ? -report.wall_force[dynamics::kTopPlate].z() : 0.0;
}

void Simulation::end_run_if(const std::optional<std::string>& reason) {
  if (!reason)
    return;
  stop_reason_ = *reason;
  phase_ = Phase::kDone;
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
  // The memory estimate walks every grain: every kMemoryCheckInterval steps, and at the end.
  if (report.step % kMemoryCheckInterval == 0 || phase_ == Phase::kDone) {
    const std::int64_t bytes = estimated_bytes();
    if (static_cast<double>(bytes) > scene_.loading.stop.max_memory) {
      return Error{ErrorCode::kResourceExhausted,
                   "loading.stop.max_memory: the run's structures hold about " +
                       std::to_string(bytes) + " bytes, over the budget of " +
                       std::to_string(static_cast<std::int64_t>(scene_.loading.stop.max_memory)) +
                       " (" + std::to_string(world_->bodies().size()) + " grains, " +
                       std::to_string(report.contact_count) + " contacts)"};
    }
  }
  return Status::Ok();
}

namespace {

template <typename T>
std::int64_t bytes_of(const std::vector<T>& values) {
  return static_cast<std::int64_t>(values.capacity() * sizeof(T));
}

}  // namespace

std::int64_t Simulation::estimated_bytes() const {
  std::int64_t bytes = world_->estimated_bytes() + bytes_of(series_);
  if (fracture_)
    bytes += bytes_of(fracture_->records());
  for (const PsdSnapshot& psd : psd_snapshots_)
    bytes += static_cast<std::int64_t>(sizeof psd) + bytes_of(psd.diameters) + bytes_of(psd.volumes);
  for (const NetworkSnapshot& n : network_snapshots_) {
    bytes += static_cast<std::int64_t>(sizeof n) + bytes_of(n.contacts) + bytes_of(n.diameters) +
             bytes_of(n.generations) + bytes_of(n.positions);
  }
  return bytes;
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
    if (scene_.loading.mode == LoadMode::kForce)
      p.applied_load = world_->applied_plate_load() * units::kForce;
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

double Simulation::current_load() const { return load() * units::kForce; }

double Simulation::load() const {
  return scene_.loading.mode == LoadMode::kForce ? world_->applied_plate_load() : plate_force_;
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
  if (plan_.psd)
    record_psd(height, load() * units::kForce);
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

}  // namespace crush::scene
