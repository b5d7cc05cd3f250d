#include "crush/dynamics/world.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <string>
#include <tuple>

#include <Eigen/LU>

#include "crush/collision/polyhedron_contact.h"

namespace crush::dynamics {
namespace {

// Runs one stage of the step and adds its wall time to `seconds`; returns what it returns.
template <typename Stage>
auto timed(double& seconds, Stage&& stage) {
  const auto start = std::chrono::steady_clock::now();
  struct Store {
    double& seconds;
    std::chrono::steady_clock::time_point start;
    ~Store() {
      seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
  } store{seconds, start};
  return stage();
}

Mat3 skew(const Vec3& v) {
  Mat3 m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

// Implicit midpoint rule for torque-free Euler equations in the body frame:
// I (w1 - w0) + h w_mid x (I w_mid) = 0, by Newton's method.
Vec3 gyroscopic_midpoint(const Vec3& inertia, const Vec3& w0, double h) {
  Vec3 w1 = w0;
  const double scale = inertia.cwiseProduct(w0).norm();
  if (scale == 0.0)
    return w0;
  for (int iteration = 0; iteration < 20; ++iteration) {
    const Vec3 mid = 0.5 * (w0 + w1);
    const Vec3 momentum = inertia.cwiseProduct(mid);
    const Vec3 residual = inertia.cwiseProduct(w1 - w0) + h * mid.cross(momentum);
    if (residual.norm() <= 1e-15 * scale)
      break;
    Mat3 jacobian = 0.5 * h * (skew(mid) * inertia.asDiagonal().toDenseMatrix() - skew(momentum));
    jacobian.diagonal() += inertia;
    w1 -= jacobian.partialPivLu().solve(residual);
  }
  return w1;
}

void hash_bytes(std::uint64_t& hash, const void* data, std::size_t size) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < size; ++i) {
    hash ^= bytes[i];
    hash *= 0x100000001b3ULL;
  }
}

}  // namespace

Status validate(const WorldSettings& s) {
  for (const auto& [name, value] :
       {std::pair{"gravity", s.gravity.z()}, std::pair{"time_step", s.time_step},
        std::pair{"theta", s.theta}, std::pair{"grain_friction", s.grain_friction},
        std::pair{"wall_friction", s.wall_friction}}) {
    if (std::isnan(value))
      return Error::invalid_argument(std::string(name) + ": not set (the scene sets it)");
  }
  if (!s.gravity.allFinite())
    return Error::invalid_argument("gravity: must be finite");
  if (!(s.time_step > 0.0) || !std::isfinite(s.time_step)) {
    return Error::invalid_argument("time_step: must be finite and > 0");
  }
  if (!(s.theta >= 0.5 && s.theta <= 1.0)) {
    return Error::invalid_argument("theta: must be in [0.5, 1]");
  }
  if (!(s.grain_friction >= 0.0) || !std::isfinite(s.grain_friction)) {
    return Error::invalid_argument("grain_friction: must be finite and >= 0");
  }
  if (!(s.wall_friction >= 0.0) || !std::isfinite(s.wall_friction)) {
    return Error::invalid_argument("wall_friction: must be finite and >= 0");
  }
  if (!(s.solver.tolerance > 0.0 && s.solver.tolerance < 1.0)) {
    return Error::invalid_argument("solver.tolerance: must be in (0, 1)");
  }
  if (s.solver.max_sweeps < 1)
    return Error::invalid_argument("solver.max_sweeps: must be >= 1");
  if (s.solver.check_interval < 1) {
    return Error::invalid_argument("solver.check_interval: must be >= 1");
  }
  if (s.solver.threads < 1 || s.solver.threads > 64)
    return Error::invalid_argument("solver.threads: must be in [1, 64]");
  if (s.solver.contacts_per_thread < 1)
    return Error::invalid_argument("solver.contacts_per_thread: must be >= 1");
  if (!(s.solver.relaxation > 0.0 && s.solver.relaxation < 2.0)) {
    return Error::invalid_argument("solver.relaxation: must be in (0, 2)");
  }
  if (!(s.narrow_phase.alert_fraction > 0.0 && s.narrow_phase.alert_fraction <= 1.0)) {
    return Error::invalid_argument("narrow_phase.alert_fraction: must be in (0, 1]");
  }
  return Status::Ok();
}

std::size_t World::ContactKeyHash::operator()(const ContactKey& k) const {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  hash_bytes(h, &k.a, sizeof k.a);
  hash_bytes(h, &k.b, sizeof k.b);
  hash_bytes(h, &k.feature, sizeof k.feature);
  return static_cast<std::size_t>(h);
}

World::World(WorldSettings settings, Container container)
    : settings_(std::move(settings)), container_(std::move(container)) {
  assert(validate(settings_).ok());
  frictionless_ = settings_.grain_friction == 0.0 && settings_.wall_friction == 0.0;
  has_gravity_ = settings_.gravity != Vec3::Zero();
  if (settings_.solver.threads > 1)
    team_ = std::make_unique<ThreadTeam>(settings_.solver.threads);
  if (container_.top_plate) {
    top_height_ = container_.top_plate->height;
    top_velocity_ = container_.top_plate->mode == TopPlateMode::kForce
                        ? 0.0
                        : container_.top_plate->velocity;
  }
}

double World::highest_grain_point() const {
  double highest = -INFINITY;
  for (const Body& body : bodies_) {
    const Eigen::Isometry3d pose = body.pose();
    for (const Vec3& v : body.shape->polyhedron.vertices())
      highest = std::max(highest, (pose * v).z());
  }
  return highest;
}

int World::add_body(Body body) {
  body.id = next_body_id_++;
  bodies_.push_back(std::move(body));
  return static_cast<int>(bodies_.size()) - 1;
}

void World::replace_body(int index, Body body) {
  assert(index >= 0 && index < static_cast<int>(bodies_.size()));
  body.id = next_body_id_++;
  bodies_[index] = std::move(body);
}

void World::remove_body(int index) {
  assert(index >= 0 && index < static_cast<int>(bodies_.size()));
  if (index + 1 != static_cast<int>(bodies_.size()))
    bodies_[index] = std::move(bodies_.back());
  bodies_.pop_back();
}

std::uint64_t World::id_of(int solver_body) const {
  const int grain_count = static_cast<int>(bodies_.size());
  if (solver_body < grain_count)
    return bodies_[solver_body].id;
  return ~std::uint64_t{0} - static_cast<std::uint64_t>(solver_body - grain_count);  // walls
}

double World::alert_distance(double radius) const {
  return settings_.narrow_phase.alert_fraction * radius;
}

double World::crosshead_height(double t) const {
  const TopPlate& plate = *container_.top_plate;
  return plate.height + plate.velocity * (t - top_placed_time_);
}

double World::applied_plate_load() const {
  if (!container_.top_plate || container_.top_plate->mode != TopPlateMode::kForce)
    return 0.0;
  return top_plate_force(time_);
}

double World::top_plate_force(double t) const {
  const TopPlate& plate = *container_.top_plate;
  return plate.force_at_start + plate.force_rate * (t - top_placed_time_);
}

Status World::set_stepping(double time_step, double tolerance, int max_sweeps) {
  WorldSettings changed = settings_;
  changed.time_step = time_step;
  changed.solver.tolerance = tolerance;
  changed.solver.max_sweeps = max_sweeps;
  if (Status valid = validate(changed); !valid)
    return valid;
  scale_warm_start(time_step / settings_.time_step);
  settings_ = std::move(changed);
  return Status::Ok();
}

void World::scale_warm_start(double ratio) {
  if (ratio == 1.0)
    return;
  for (auto& [key, impulse] : warm_start_)
    impulse *= ratio;
}

Status World::place_top_plate(const TopPlate& plate) {
  if (!std::isfinite(plate.height) || plate.height <= container_.bottom_height) {
    return Error::invalid_argument("top_plate.height: must be finite and above the bottom plate");
  }
  if (plate.mode == TopPlateMode::kForce && !(plate.mass > 0.0 && std::isfinite(plate.mass))) {
    return Error::invalid_argument("top_plate.mass: must be finite and > 0");
  }
  if (plate.mode == TopPlateMode::kDriven && !(plate.mass >= 0.0 && std::isfinite(plate.mass))) {
    return Error::invalid_argument("top_plate.mass: must be finite and >= 0");
  }
  if (plate.mode == TopPlateMode::kDriven &&
      !(plate.machine_stiffness > 0.0 && std::isfinite(plate.machine_stiffness))) {
    return Error::invalid_argument("top_plate.machine_stiffness: must be finite and > 0");
  }
  container_.top_plate = plate;
  top_height_ = plate.height;
  top_velocity_ = plate.mode == TopPlateMode::kForce ? 0.0 : plate.velocity;
  top_placed_time_ = time_;
  return Status::Ok();
}

Result<StepReport> World::step() {
  StepReport report;
  if (Status stepped = advance(0, report); !stepped.ok())
    return stepped.error();
  ++step_count_;
  fill_report(report);
  return report;
}

Status World::advance(int depth, StepReport& report) {
  StageTimes& times = report.times;
  timed(times.pose_shapes, [&] { pose_shapes(); });
  timed(times.wall_contacts, [&] { find_wall_contacts(); });
  timed(times.broad_phase, [&] { find_pairs(); });
  timed(times.narrow_phase, [&] { find_pair_contacts(); });
  timed(times.free_velocities, [&] { free_velocities(); });
  const int warm_started = timed(times.assemble_problem, [&] { return assemble_problem(); });
  const SolverStats solver = timed(times.solve_contacts, [&] { return solve_contacts(); });
  if (Status solved = check_solution(solver); !solved.ok())
    return solved;
  if (depth < kMaxStepHalvings && outruns_its_contacts())
    return advance_in_halves(depth, report);
  add_solver_stats(report, warm_started, solver);
  timed(times.integrate_positions, [&] { integrate_positions(); });
  return Status::Ok();
}

Status World::advance_in_halves(int depth, StepReport& report) {
  const double h = settings_.time_step;
  scale_warm_start(0.5);
  settings_.time_step = 0.5 * h;
  Status halves = advance(depth + 1, report);
  if (!halves.ok()) {
    settings_.time_step = h;
    return halves;
  }
  const std::unordered_map<ContactKey, Vec3, ContactKeyHash> first_half = warm_start_;
  halves = advance(depth + 1, report);
  settings_.time_step = h;
  // Each contact's impulse over the whole step, the sum of its halves', for the records
  // (contact forces are impulse / h: the mean force of the step, as in a step not halved)
  // and the next step's warm start. A contact of the first half only has separated.
  for (auto& [key, impulse] : warm_start_) {
    if (const auto first = first_half.find(key); first != first_half.end())
      impulse += first->second;
  }
  for (std::size_t k = 0; k < records_.size(); ++k) {
    if (const auto first = first_half.find(record_keys_[k]); first != first_half.end())
      records_[k].impulse += first->second;
  }
  return halves;
}

bool World::outruns_its_contacts() const {
  const double h = settings_.time_step;
  const double theta = settings_.theta;
  double top_travel = 0.0;
  if (container_.top_plate && container_.top_plate->mode != TopPlateMode::kKinematic) {
    top_travel = h * std::abs((1.0 - theta) * top_velocity_ +
                              theta * problem_.bodies[wall_body(kTopPlate)].velocity.z());
  }
  for (std::size_t i = 0; i < bodies_.size(); ++i) {
    const Body& body = bodies_[i];
    if (body.kind != BodyKind::kDynamic)
      continue;
    const SolverBody& solved = problem_.bodies[i];
    const double speed = ((1.0 - theta) * body.velocity + theta * solved.velocity).norm();
    const double spin =
        ((1.0 - theta) * body.angular_velocity + theta * solved.angular_velocity).norm();
    const collision::PosedPolyhedron& grain = posed_[i];
    const double travel = h * (speed + spin * grain.bounding_radius);
    const double alert = alert_distance(grain.bounding_radius);
    if (travel + top_travel <= kMaxUnseenTravel * alert)
      continue;
    // Fast enough to go deeper than its alert distance into a wall it has not been seen to
    // touch: is a wall within its reach? (Its bounding sphere's gap to each wall.)
    const Vec3& c = grain.center;
    const double reach = travel + alert;
    if (c.z() - grain.bounding_radius - container_.bottom_height < reach)
      return true;
    if (container_.top_plate && top_height_ - c.z() - grain.bounding_radius < reach + top_travel)
      return true;
    if (const auto& wall = container_.side_wall;
        wall && wall->radius - std::hypot(c.x() - wall->axis_x, c.y() - wall->axis_y) -
                        grain.bounding_radius < reach)
      return true;
  }
  return false;
}

void World::add_solver_stats(StepReport& report, int warm_started, const SolverStats& solver) {
  report.warm_started = warm_started;
  if (report.sub_steps++ == 0) {
    report.solver = solver;
    return;
  }
  SolverStats& sum = report.solver;
  sum.sweeps += solver.sweeps;
  sum.converged = sum.converged && solver.converged;
  sum.change = std::max(sum.change, solver.change);
  sum.residual = std::max(sum.residual, solver.residual);
  sum.contact_updates += solver.contact_updates;
  sum.cone_solves += solver.cone_solves;
  sum.newton_fallbacks += solver.newton_fallbacks;
  sum.block_solves += solver.block_solves;
}

Status World::check_solution(const SolverStats& solver) const {
  if (solver.failed_contact >= 0) {
    const SolverContact& bad = problem_.contacts[solver.failed_contact];
    return Error::internal("solver produced a non-finite impulse at contact " +
                           std::to_string(solver.failed_contact) + " between bodies " +
                           std::to_string(bad.body_a) + " and " + std::to_string(bad.body_b) +
                           " at step " + std::to_string(step_count_));
  }
  for (std::size_t i = 0; i < bodies_.size(); ++i) {  // bodies without contacts too
    const SolverBody& solved = problem_.bodies[i];
    if (!solved.velocity.allFinite() || !solved.angular_velocity.allFinite()) {
      return Error::internal("non-finite velocity of body " + std::to_string(i) + " at step " +
                             std::to_string(step_count_) + " (no contact involved)");
    }
  }
  return Status::Ok();
}

void World::fill_report(StepReport& report) const {
  report.step = step_count_;
  report.time = time_;
  report.contact_count = static_cast<int>(problem_.contacts.size());
  report.pair_candidates = static_cast<int>(pairs_.size());
  for (const Body& body : bodies_)
    report.kinetic_energy += body.kinetic_energy();
  for (Vec3& force : report.wall_force)
    force.setZero();
  for (const ContactRecord& record : records_) {
    if (record.body_a < 0)
      report.wall_force[-1 - record.body_a] += record.impulse;
  }
  for (Vec3& force : report.wall_force)
    force /= settings_.time_step;
  report.top_plate_height = top_height_;
  report.top_plate_velocity = top_velocity_;
  report.side_wall_tests = side_wall_tests_;
  report.gravity_bodies = gravity_bodies_;
}

void World::pose_shapes() {
  posed_.resize(bodies_.size());
  for (std::size_t i = 0; i < bodies_.size(); ++i) {
    posed_[i].update(bodies_[i].shape->polyhedron, bodies_[i].pose());
  }
}

void World::add_manifold(int a, int b, const collision::ContactManifold& manifold) {
  for (const collision::ContactPoint& point : manifold.active_points()) {
    detected_.push_back({a, b, manifold.normal, point});
    keys_.push_back({id_of(a), id_of(b), point.feature_id});
  }
}

void World::find_wall_contacts() {
  side_wall_tests_ = 0;
  detected_.clear();
  keys_.clear();
  const geometry::Plane bottom{Vec3::UnitZ(), container_.bottom_height};
  const geometry::Plane top{-Vec3::UnitZ(), -top_height_};
  for (int i = 0; i < static_cast<int>(bodies_.size()); ++i) {
    const collision::PosedPolyhedron& grain = posed_[i];
    const double alert = alert_distance(grain.bounding_radius);
    if (auto m = collision::collide_with_plane(bottom, grain, alert)) {
      add_manifold(wall_body(kBottomPlate), i, *m);
    }
    if (container_.top_plate) {
      if (auto m = collision::collide_with_plane(top, grain, alert)) {
        add_manifold(wall_body(kTopPlate), i, *m);
      }
    }
    if (container_.side_wall) {
      ++side_wall_tests_;
      cylinder_manifolds_.clear();
      collision::collide_with_cylinder(*container_.side_wall, grain, alert, cylinder_manifolds_);
      for (const auto& m : cylinder_manifolds_)
        add_manifold(wall_body(kSideWall), i, m);
    }
  }
  find_plate_on_bottom();
}

// A top plate that moves under a force or a spring rests on the bottom plate when nothing is
// left between them, instead of falling through it: one frictionless contact between the two
// plates, on the axis, found once the plate is within two steps of travel of the bottom plate
// (as grains are, by the alert distance, before they touch). It is a contact of the problem
// but not a record: records are contacts on grains.
void World::find_plate_on_bottom() {
  if (!container_.top_plate || container_.top_plate->mode == TopPlateMode::kKinematic)
    return;
  const TopPlate& plate = *container_.top_plate;
  const double h = settings_.time_step;
  const double push = plate.mode == TopPlateMode::kForce
                          ? std::abs(top_plate_force(time_ + h)) / std::max(plate.mass, 1e-300)
                          : 0.0;
  const double travel = 2.0 * h * (std::abs(top_velocity_) + h * (push + settings_.gravity.norm()));
  const double gap = top_height_ - container_.bottom_height;
  if (!(gap < travel))
    return;
  collision::ContactPoint point;
  point.point = Vec3(0.0, 0.0, container_.bottom_height + 0.5 * gap);
  point.gap = gap;
  detected_.push_back({wall_body(kBottomPlate), wall_body(kTopPlate), Vec3::UnitZ(), point});
  keys_.push_back({id_of(wall_body(kBottomPlate)), id_of(wall_body(kTopPlate)), 0});
}

void World::find_pairs() {
  const std::size_t grain_count = bodies_.size();
  boxes_.resize(grain_count);
  margins_.resize(grain_count);
  for (std::size_t i = 0; i < grain_count; ++i) {
    boxes_[i] = posed_[i].box;
    margins_[i] = 0.5 * alert_distance(posed_[i].bounding_radius);
  }
  broad_phase_.find_pairs(boxes_, margins_, pairs_);
}

// Each pair's search starts from last step's common-plane normal of the same two bodies.
void World::find_pair_contacts() {
  std::unordered_map<ContactKey, Vec3, ContactKeyHash> normals;
  for (const auto& [i, j] : pairs_) {
    const ContactKey pair_key{bodies_[i].id, bodies_[j].id, 0};
    const auto previous = previous_normals_.find(pair_key);
    const Vec3* seed = previous == previous_normals_.end() ? nullptr : &previous->second;
    if (auto m = collision::collide_polyhedra(posed_[i], posed_[j], settings_.narrow_phase, seed)) {
      add_manifold(i, j, *m);
      normals.emplace(pair_key, m->normal);
    }
  }
  previous_normals_ = std::move(normals);
}

void World::free_velocities() {
  gravity_bodies_ = 0;
  const double h = settings_.time_step;
  const int grain_count = static_cast<int>(bodies_.size());
  problem_.bodies.resize(grain_count + 3);
  for (int i = 0; i < grain_count; ++i) {
    const Body& body = bodies_[i];
    SolverBody& solver_body = problem_.bodies[i];
    solver_body.position = body.position;
    solver_body.velocity = body.velocity;
    solver_body.angular_velocity = body.angular_velocity;
    if (body.kind != BodyKind::kDynamic) {
      solver_body.inverse_mass.setZero();
      solver_body.inverse_inertia.setZero();
      continue;
    }
    if (has_gravity_) {
      solver_body.velocity += h * settings_.gravity;
      ++gravity_bodies_;
    }
    if (body.applied_force != Vec3::Zero())
      solver_body.velocity += h / body.mass * body.applied_force;
    if (body.angular_velocity != Vec3::Zero()) {
      const Vec3 body_omega = body.orientation.conjugate() * body.angular_velocity;
      solver_body.angular_velocity =
          body.orientation * gyroscopic_midpoint(body.principal_inertia, body_omega, h);
    }
    solver_body.inverse_mass = Vec3::Constant(1.0 / body.mass);
    solver_body.inverse_inertia = body.inverse_world_inertia();
  }
  for (int wall = 0; wall < 3; ++wall)
    problem_.bodies[grain_count + wall] = SolverBody{};
  double squared_speeds = 0.0;
  for (const Body& body : bodies_)
    squared_speeds += body.velocity.squaredNorm();
  problem_.velocity_scale = std::max({settings_.gravity.norm() * h, std::abs(top_velocity_),
                                      std::sqrt(squared_speeds / std::max(grain_count, 1)),
                                      1e-300});
  if (container_.top_plate) {
    const TopPlate& plate = *container_.top_plate;
    SolverBody& top = problem_.bodies[wall_body(kTopPlate)];
    top.position = Vec3(0.0, 0.0, top_height_);
    if (plate.mode == TopPlateMode::kKinematic) {
      top.velocity = Vec3(0.0, 0.0, plate.velocity);
    } else if (plate.mode == TopPlateMode::kDriven) {
      const double theta = settings_.theta;
      const double k = plate.machine_stiffness;
      problem_.velocity_scale = std::max(problem_.velocity_scale, std::abs(plate.velocity));
      const double lag = crosshead_height(time_ + theta * h) - top_height_ -
                         theta * (1.0 - theta) * h * top_velocity_;
      const double effective_mass = plate.mass + theta * theta * h * h * k;
      top.velocity = Vec3(0.0, 0.0, (plate.mass * top_velocity_ + h * k * lag) / effective_mass);
      top.inverse_mass = Vec3(0.0, 0.0, 1.0 / effective_mass);
    } else {
      const double force = top_plate_force(time_ + settings_.theta * h);
      const double acceleration = settings_.gravity.z() - force / plate.mass;
      top.velocity = Vec3(0.0, 0.0, top_velocity_ + h * acceleration);
      top.inverse_mass = Vec3(0.0, 0.0, 1.0 / plate.mass);
    }
  }
}

int World::assemble_problem() {
  int warm_started = 0;
  const double h = settings_.time_step;
  const double theta = settings_.theta;
  const int grain_count = static_cast<int>(bodies_.size());
  auto start_velocity = [&](int body, const Vec3& lever) -> Vec3 {
    if (body < grain_count) {
      return bodies_[body].velocity + bodies_[body].angular_velocity.cross(lever);
    }
    if (body == wall_body(kTopPlate))
      return Vec3(0.0, 0.0, top_velocity_);
    return Vec3::Zero();
  };
  // Centripetal acceleration of the material point: over a step the rigid motion moves it by
  // h u + (h^2 / 2) w x (w x l) (the Cayley rotation to second order).
  auto centripetal = [&](int body, const Vec3& lever) -> Vec3 {
    if (body >= grain_count)
      return Vec3::Zero();
    const Vec3& omega = bodies_[body].angular_velocity;
    return omega.cross(omega.cross(lever));
  };
  auto& contacts = problem_.contacts;
  contacts.resize(detected_.size());
  for (std::size_t c = 0; c < detected_.size(); ++c) {
    const DetectedContact& d = detected_[c];
    SolverContact& contact = contacts[c];
    contact.body_a = d.a;
    contact.body_b = d.b;
    const Vec3 t1 = d.normal.unitOrthogonal();
    contact.frame.row(0) = d.normal;
    contact.frame.row(1) = t1;
    contact.frame.row(2) = d.normal.cross(t1);
    contact.lever_a =
        d.a < grain_count ? Vec3(d.point.point - bodies_[d.a].position) : Vec3::Zero();
    contact.lever_b =
        d.b < grain_count ? Vec3(d.point.point - bodies_[d.b].position) : Vec3::Zero();
    contact.friction = d.b >= grain_count  ? 0.0  // plate on plate
                       : d.a < grain_count ? settings_.grain_friction
                                           : settings_.wall_friction;
    const double start_normal_velocity =
        d.normal.dot(start_velocity(d.b, contact.lever_b) - start_velocity(d.a, contact.lever_a));
    const double anticipated_gap = d.point.gap + (1.0 - theta) * h * start_normal_velocity;
    // The second-order gap change of the rotation, so that a grain rolling or pivoting on a
    // contact keeps its gap instead of sinking by h^2 w^2 l / 2 a step (which would also lift
    // its centre of mass and create potential energy). A penetrated contact keeps its
    // penetration: only that drift is compensated, never the penetration itself.
    const double rotation_drift =
        0.5 * h * h *
        d.normal.dot(centripetal(d.b, contact.lever_b) - centripetal(d.a, contact.lever_a));
    contact.gap_bias = (std::max(anticipated_gap, 0.0) + rotation_drift) / (theta * h);
    compute_delassus(problem_, contact);
    const auto warm = warm_start_.find(keys_[c]);
    warm_started += warm != warm_start_.end();
    contact.impulse = warm == warm_start_.end() ? Vec3::Zero() : Vec3(contact.frame * warm->second);
    if (frictionless_ || contact.friction == 0.0)
      contact.impulse.tail<2>().setZero();
    contact.impulse.x() = std::max(contact.impulse.x(), 0.0);
  }
  for (const SolverContact& contact : contacts)
    apply_impulse(problem_, contact, contact.impulse);
  return warm_started;
}

SolverStats World::solve_contacts() {
  return solve_nsgs(problem_, settings_.solver, frictionless_, team_.get());
}

void World::integrate_positions() {
  const double h = settings_.time_step;
  const double theta = settings_.theta;
  const int grain_count = static_cast<int>(bodies_.size());
  for (int i = 0; i < grain_count; ++i) {
    Body& body = bodies_[i];
    if (body.kind == BodyKind::kFixed)
      continue;
    if (body.kind == BodyKind::kKinematic) {
      body.position += h * body.velocity;
      continue;
    }
    const SolverBody& solved = problem_.bodies[i];
    body.position += h * ((1.0 - theta) * body.velocity + theta * solved.velocity);
    const Vec3 omega_theta =
        (1.0 - theta) * body.angular_velocity + theta * solved.angular_velocity;
    const Vec3 half_step = 0.5 * h * (body.orientation.conjugate() * omega_theta);
    const Eigen::Quaterniond cayley =
        Eigen::Quaterniond(1.0, half_step.x(), half_step.y(), half_step.z()).normalized();
    // The solved angular velocity is R_m w_m+1 (body components in the frame of step m); at
    // the end of the step the body frame has turned to R_m+1.
    const Vec3 body_omega = body.orientation.conjugate() * solved.angular_velocity;
    body.orientation = (body.orientation * cayley).normalized();
    body.velocity = solved.velocity;
    body.angular_velocity = body.orientation * body_omega;
  }
  if (container_.top_plate) {
    const double next_velocity = problem_.bodies[wall_body(kTopPlate)].velocity.z();
    top_height_ += h * ((1.0 - theta) * top_velocity_ + theta * next_velocity);
    top_velocity_ = next_velocity;
  }
  // Records and warm start for the next step.
  records_.clear();
  record_keys_.clear();
  std::unordered_map<ContactKey, Vec3, ContactKeyHash> warm;
  warm.reserve(problem_.contacts.size());
  for (std::size_t c = 0; c < problem_.contacts.size(); ++c) {
    const SolverContact& contact = problem_.contacts[c];
    const DetectedContact& d = detected_[c];
    const Vec3 world_impulse = contact.frame.transpose() * contact.impulse;
    warm.emplace(keys_[c], world_impulse);
    if (d.b >= grain_count)
      continue;  // the plate on the bottom plate: not a contact on a grain
    record_keys_.push_back(keys_[c]);
    records_.push_back({d.a < grain_count ? d.a : -1 - (d.a - grain_count),
                        d.b,
                        d.point.point,
                        d.normal,
                        d.point.gap,
                        world_impulse});
  }
  warm_start_ = std::move(warm);
  time_ += h;
}

namespace {

template <typename T>
std::int64_t bytes_of(const std::vector<T>& values) {
  return static_cast<std::int64_t>(values.capacity() * sizeof(T));
}

// A hash map's nodes, its bucket array and the allocator's bookkeeping of each node.
template <typename Map>
std::int64_t bytes_of_map(const Map& map) {
  constexpr std::int64_t kNodeOverhead = 32;
  return static_cast<std::int64_t>(map.size()) *
             static_cast<std::int64_t>(sizeof(typename Map::value_type) + kNodeOverhead) +
         static_cast<std::int64_t>(map.bucket_count() * sizeof(void*));
}

}  // namespace

std::int64_t World::estimated_bytes() const {
  std::int64_t bytes = bytes_of(bodies_) + bytes_of(posed_);
  for (const Body& body : bodies_) {
    const geometry::ConvexPolyhedron& shape = body.shape->polyhedron;
    bytes += static_cast<std::int64_t>(sizeof(GrainShape)) + bytes_of(shape.vertices());
    for (const auto& face : shape.faces())
      bytes += static_cast<std::int64_t>(sizeof(face)) + bytes_of(face);
  }
  for (const collision::PosedPolyhedron& posed : posed_)
    bytes += bytes_of(posed.vertices) + bytes_of(posed.face_planes);
  bytes += bytes_of(boxes_) + bytes_of(margins_) + bytes_of(pairs_) + bytes_of(detected_) +
           bytes_of(keys_) + bytes_of(problem_.bodies) + bytes_of(problem_.contacts) +
           bytes_of(records_) + bytes_of_map(warm_start_) + bytes_of_map(previous_normals_);
  return bytes;
}

std::uint64_t World::state_hash() const {
  std::uint64_t hash = 0xcbf29ce484222325ULL;
  for (const Body& body : bodies_) {
    hash_bytes(hash, body.position.data(), 3 * sizeof(double));
    hash_bytes(hash, body.orientation.coeffs().data(), 4 * sizeof(double));
    hash_bytes(hash, body.velocity.data(), 3 * sizeof(double));
    hash_bytes(hash, body.angular_velocity.data(), 3 * sizeof(double));
  }
  hash_bytes(hash, &top_height_, sizeof top_height_);
  hash_bytes(hash, &top_velocity_, sizeof top_velocity_);
  hash_bytes(hash, &time_, sizeof time_);
  return hash;
}

}  // namespace crush::dynamics
