// The world: grains in an oedometer (bottom plate, optional top plate and side cylinder) and the
// Moreau-Jean time step that moves them.
//
// One step (World::step) reads as a table of contents:
//   pose_shapes          world vertices and face planes of every grain, from its pose
//   find_wall_contacts   plate and cylinder contacts, grain by grain; the top plate on the
//                        bottom plate when nothing is left between them
//   find_pairs           broad phase: grain pairs whose boxes (with margins) overlap
//   find_pair_contacts   narrow phase: the common plane and contact points of each pair
//   free_velocities      v_free = v + h M^-1 F_ext; gyroscopic term by the implicit midpoint rule
//   assemble_problem     local frames, Delassus blocks, gap anticipation, warm start
//   solve_contacts       NSGS (nsgs.h) for the contact impulses
//   check_solution       a non-finite impulse or velocity fails the step, the world unchanged
//   outruns_its_contacts if the solved motion carries a point farther than its contacts were
//                        looked for, the step is taken again as two halves (advance_in_halves)
//   integrate_positions  x += h ((1 - theta) v_m + theta v_m+1); R = R_m cay(h w_theta)
//   fill_report          wall forces, kinetic energy, plate state (timings are taken per stage)
//
// The gyroscopic term. Torque-free rotation is integrated in the body frame by the implicit
// midpoint rule, I (w1 - w0) = -h w_mid x I w_mid (solved by Newton), and the orientation by the
// Cayley transform of h w_mid. That pair conserves kinetic energy and the world angular momentum
// exactly (up to round-off): (1 + h/2 [w]x) I w1 = (1 - h/2 [w]x) I w0 is the midpoint equation,
// so R1 I w1 = R0 I w0 with R1 = R0 cay(h w). With theta = 0.5 (default) positions follow the
// same midpoint velocities; theta > 0.5 adds numerical dissipation.
//
// The driven plate. A kinematic plate that presses a rigid, locked column of grains onto the
// bottom plate poses a contact problem with no finite solution: no impulse can stop a plate
// that must move. A real press is not rigid. Its frame, load cell and platens deflect, a few
// micrometres per kilonewton, and the force on the sample grows as the crosshead advances
// (ASTM E4 / ISO 7500 machines; Dieterich 1979 and Gu et al. 1984 model the machine as a
// spring in series with the sample). So under displacement control the plate is a body of mass
// m moving along z, pushed by a spring of stiffness k from a crosshead at z_c(t) = z_0 + v t:
//   m dv/dt = k (z_c(t) - z) + contact forces,
// the crosshead carrying the plate's weight. The spring is integrated with the same theta rule
// as the positions, z_theta = z + theta h ((1 - theta) v + theta v+), which makes it implicit:
//   (m + theta^2 h^2 k) v+ = m v + h k (z_c(t + theta h) - z - theta (1 - theta) h v) + r_z.
// The plate enters the contact problem with that effective mass, so every problem has a finite
// solution and the force builds as k times the lag behind the crosshead. For theta = 1/2 the
// free plate-spring oscillator conserves its energy exactly. As k grows, the plate tends to the
// kinematic one, and the jam returns.
//
// Only what the settings call for is run: no cylinder tests without a side wall, no cone
// projection when every friction coefficient is zero, no gravity term when gravity is zero.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <unordered_map>
#include <vector>

#include "crush/collision/broad_phase.h"
#include "crush/collision/contact.h"
#include "crush/collision/wall_contact.h"
#include "crush/common/byte_stream.h"
#include "crush/common/result.h"
#include "crush/dynamics/body.h"
#include "crush/dynamics/contact_problem.h"
#include "crush/dynamics/nsgs.h"

namespace crush::dynamics {

enum class TopPlateMode {
  kKinematic,  // moves at a prescribed velocity, whatever it meets (an ideal, rigid machine)
  kDriven,     // displacement control through the loading machine: a body of its own mass
               // moving along z, tied by a spring of stiffness machine_stiffness to a
               // crosshead that descends at `velocity` (see "The driven plate" above)
  kForce,      // a body of its own mass moving along z, pushed down by F(t) (force control)
};

struct TopPlate {
  TopPlateMode mode = TopPlateMode::kKinematic;
  double height = 1.0;    // initial z of the plate (length), above the bottom plate
  double velocity = 0.0;  // kinematic, driven: prescribed (crosshead) dz/dt (length/time; < 0
                          // descends)
  double mass = 1.0;      // force: plate mass (> 0); driven: (>= 0, 0: a massless platen)
  double machine_stiffness = 0.0;  // driven: spring between crosshead and plate (force/length,
                                   // > 0)
  // force: F(t) = force_at_start + force_rate (t - t_placed), pushing down; t_placed is when
  // the plate was placed (construction or place_top_plate).
  double force_at_start = 0.0;  // force
  double force_rate = 0.0;      // force/time
};

struct Container {
  double bottom_height = 0.0;                        // z of the bottom plate
  std::optional<TopPlate> top_plate;                 // none: open top
  std::optional<collision::CylinderWall> side_wall;  // none: no side wall
};

// The physics has no defaults here: the scene spec holds them (scene_spec.h) and
// Simulation::build sets every field from the scene. A field left unset is NaN, which
// validate() refuses, naming it. (Engine tests state theirs: tests/support/world_settings.h.)
inline constexpr double kUnset = std::numeric_limits<double>::quiet_NaN();
struct WorldSettings {
  Vec3 gravity = Vec3::Constant(kUnset);  // acceleration (the paper's unit a_c = 9.8 m/s^2)
  double time_step = kUnset;              // h (time; paper 5e-5 s = 9.9e-4 t_c)
  double theta = kUnset;                  // Moreau-Jean theta, [0.5, 1]
  double grain_friction = kUnset;         // mu_p, >= 0
  double wall_friction = kUnset;          // mu_w, >= 0
  SolverSettings solver;
  collision::NarrowPhaseSettings narrow_phase;
};

Status validate(const WorldSettings& settings);

enum Wall : int { kBottomPlate = 0, kTopPlate = 1, kSideWall = 2 };

// A solved contact point, for the stages that read a step (fracture, analysis).
struct ContactRecord {
  int body_a = 0;  // grain index, or -1 - Wall for a wall
  int body_b = 0;  // grain index
  Vec3 point = Vec3::Zero();
  Vec3 normal = Vec3::UnitZ();  // from A to B
  double gap = 0.0;
  Vec3 impulse = Vec3::Zero();  // world impulse on B (force = impulse / h)
};

struct StageTimes {  // seconds of wall time per stage of the last step
  double pose_shapes = 0, wall_contacts = 0, broad_phase = 0, narrow_phase = 0,
         free_velocities = 0, assemble_problem = 0, solve_contacts = 0, integrate_positions = 0;

  double detection() const { return wall_contacts + broad_phase + narrow_phase; }
  double total() const {
    return pose_shapes + detection() + free_velocities + assemble_problem + solve_contacts +
           integrate_positions;
  }
  StageTimes& operator+=(const StageTimes& other) {
    pose_shapes += other.pose_shapes;
    wall_contacts += other.wall_contacts;
    broad_phase += other.broad_phase;
    narrow_phase += other.narrow_phase;
    free_velocities += other.free_velocities;
    assemble_problem += other.assemble_problem;
    solve_contacts += other.solve_contacts;
    integrate_positions += other.integrate_positions;
    return *this;
  }
};

struct StepReport {
  std::int64_t step = 0;
  double time = 0.0;  // after the step
  int contact_count = 0;
  int pair_candidates = 0;
  int warm_started = 0;  // contacts that found last step's impulse (same bodies and features)
  SolverStats solver;
  double kinetic_energy = 0.0;
  std::array<Vec3, 3> wall_force;  // force each wall exerts on the grains (Wall index)
  double top_plate_height = 0.0;
  double top_plate_velocity = 0.0;
  StageTimes times;
  // Entries into the stages a scene can switch off, this step: grain-cylinder contact tests
  // (none without a side wall) and bodies given gravity (none without gravity).
  int side_wall_tests = 0;
  int gravity_bodies = 0;
  // The steps integrated: 1, or more when the step was halved (World::kMaxStepHalvings). The
  // solver's counts are summed over them, its residual and change are the largest.
  int sub_steps = 0;
};

class World {
 public:
  World(WorldSettings settings, Container container);

  // Adds a body and gives it a new id (Body::id); returns its index.
  int add_body(Body body);
  // Replaces the body at `index` by a new one (with a new id), e.g. a fragment of it.
  void replace_body(int index, Body body);
  // Removes the body at `index`; the last body takes its index.
  void remove_body(int index);
  const std::vector<Body>& bodies() const { return bodies_; }
  std::vector<Body>& bodies() { return bodies_; }
  const Container& container() const { return container_; }
  const WorldSettings& settings() const { return settings_; }

  // One Moreau-Jean step. Error (kInternal) if the solver produced a non-finite impulse; the
  // message names the contact, and the state is left as it was before the step (or, in a
  // halved step, before the half that failed).
  //
  // A step whose motion would outrun its wall contacts (outruns_its_contacts) is halved, and
  // each half again, up to kMaxStepHalvings times (2^6 = 64 sub-steps): a load step a million
  // times a grain's weight flips the grain within one step of the paper's h. The records and
  // the warm start then hold each contact's impulse summed over the sub-steps, so forces are
  // the step's mean as in a step not halved. StepReport::sub_steps counts the sub-steps.
  static constexpr int kMaxStepHalvings = 6;
  Result<StepReport> step();

  // Changes the time step and the solver's stop rule from the next step on (a preparation
  // protocol deposits with a larger step and a coarser tolerance than it loads with). The warm
  // starts are impulses, so they are scaled by the ratio of the steps. Error if out of range
  // (validate()); the world is then unchanged.
  Status set_stepping(double time_step, double tolerance, int max_sweeps);

  // Puts (or replaces) the top plate, at rest at plate.height, its load ramp starting now:
  // loading after a deposition with an open top. Error if the height is not above the bottom.
  Status place_top_plate(const TopPlate& plate);

  // Highest z of any grain vertex (-inf without grains): where a top plate can be placed.
  double highest_grain_point() const;

  double time() const { return time_; }
  std::int64_t step_count() const { return step_count_; }
  double top_plate_height() const { return top_height_; }
  double top_plate_velocity() const { return top_velocity_; }
  // Force control: the load the machine applies now, F(t) (0 for any other plate, or none).
  double applied_plate_load() const;
  // Contacts of the last step with their impulses.
  const std::vector<ContactRecord>& contacts() const { return records_; }
  // The contact problem of the last step as the solver left it (impulses and body velocities
  // solved), for solver diagnostics.
  const ContactProblem& last_problem() const { return problem_; }
  // Checkpoint of the whole dynamic state (container, bodies with their shapes, time, plate,
  // warm-start impulses): a world made with the same settings and restored from it continues
  // bitwise like the original.
  void save(ByteWriter& out) const;
  Status restore(ByteReader& in);

  // FNV-1a hash of every body's position, orientation and velocities, the plate state and time.
  std::uint64_t state_hash() const;
  // The bytes this world's structures hold, estimated from their sizes (shapes and their posed
  // copies, contacts, warm starts, scratch): what a memory budget compares (simulation.h).
  std::int64_t estimated_bytes() const;

 private:
  // Warm-start keys use body ids, which survive replacing or removing other bodies.
  struct ContactKey {
    std::uint64_t a, b;
    std::uint64_t feature;
    bool operator==(const ContactKey&) const = default;
  };
  struct ContactKeyHash {
    std::size_t operator()(const ContactKey& k) const;
  };
  struct DetectedContact {
    int a, b;  // solver body indices (walls after the grains)
    Vec3 normal;
    collision::ContactPoint point;
  };

  void pose_shapes();
  void find_wall_contacts();  // starts the step's contact list
  void find_plate_on_bottom();
  void find_pairs();
  void find_pair_contacts();
  void add_manifold(int a, int b, const collision::ContactManifold& manifold);
  void free_velocities();
  int assemble_problem();  // returns the number of warm-started contacts
  SolverStats solve_contacts();
  Status check_solution(const SolverStats& solver) const;
  // One step of the current h, from detection to positions; `depth` halvings deep.
  Status advance(int depth, StepReport& report);
  // The step taken again as two steps of h / 2; the world's h is h again after it.
  Status advance_in_halves(int depth, StepReport& report);
  // True if the solved velocities would carry a point of a grain near a wall (or a force or
  // driven plate toward it) farther than kMaxUnseenTravel alert distances in the step
  // (h (|v| + |w| R), theta-mean velocities). A wall contact farther than the alert distance
  // at the start of the step was not looked for, so it could close unseen, and penetration is
  // never pushed back; within the bound it is at most one alert distance deep. Grain pairs are
  // left to the scheme's own bound (one step of travel): a fragment flung across the bed
  // halving every step of the whole bed costs 3 times the time of the late paper bed.
  bool outruns_its_contacts() const;
  static constexpr double kMaxUnseenTravel = 2.0;
  void add_solver_stats(StepReport& report, int warm_started, const SolverStats& solver);
  void scale_warm_start(double ratio);
  void integrate_positions();
  void fill_report(StepReport& report) const;
  // The checkpointed state's one field list (world_checkpoint.cpp), for a Saver or a Loader;
  // Self is World or const World.
  template <typename Archive, typename Self>
  static void checkpoint_fields(Archive& ar, Self& world);

  int wall_body(Wall wall) const { return static_cast<int>(bodies_.size()) + wall; }
  std::uint64_t id_of(int solver_body) const;
  double alert_distance(double radius) const;
  double top_plate_force(double t) const;
  double crosshead_height(double t) const;  // driven plate: z_c(t)

  WorldSettings settings_;
  Container container_;
  bool frictionless_ = false;
  bool has_gravity_ = false;
  std::vector<Body> bodies_;
  double time_ = 0.0;
  std::int64_t step_count_ = 0;
  double top_height_ = 0.0;
  double top_velocity_ = 0.0;
  double top_placed_time_ = 0.0;
  std::uint64_t next_body_id_ = 1;

  // Per-step scratch, kept to avoid reallocation.
  std::vector<collision::PosedPolyhedron> posed_;
  std::vector<collision::Aabb> boxes_;
  std::vector<double> margins_;
  std::vector<std::pair<int, int>> pairs_;
  std::vector<collision::ContactManifold> cylinder_manifolds_;
  int side_wall_tests_ = 0;  // this step's, for StepReport
  int gravity_bodies_ = 0;
  std::vector<DetectedContact> detected_;
  std::vector<ContactKey> keys_;
  ContactProblem problem_;
  std::vector<ContactRecord> records_;
  std::vector<ContactKey> record_keys_;  // each record's contact, for a halved step's sums
  collision::BroadPhase broad_phase_;
  std::unique_ptr<ThreadTeam> team_;  // settings_.solver.threads > 1 only
  std::unordered_map<ContactKey, Vec3, ContactKeyHash> warm_start_;        // world impulses
  std::unordered_map<ContactKey, Vec3, ContactKeyHash> previous_normals_;  // by id pair
};

}  // namespace crush::dynamics
