// The run loop: a scene from preparation to its stop condition.
//
// Simulation::create builds the world from the scene: grains generated (or given) and placed on
// a loose lattice in the cylinder, walls as the container says, the fracture stage only if the
// scene has a fracture block, PSD and network snapshots only where outputs ask for them.
// advance() is one step of the current phase:
//   preparation  deposition under gravity; relaxation ends when the kinetic energy falls below
//                the threshold (or at max_time); then the top plate is placed above the bed
//   loading      displacement or force control until the first stop condition is met
// Everything reported is SI (the engine runs in the paper's units, units.h).
//
// checkpoint() captures the complete state (world, fracture, run-loop counters and outputs so
// far); restore() on a fresh Simulation of the same scene continues bitwise like the original
// run (same state hash).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "crush/common/result.h"
#include "crush/dynamics/world.h"
#include "crush/fracture/fracture.h"
#include "crush/scene/scene_spec.h"
#include "crush/scene/stage_plan.h"

namespace crush::scene {

enum class Phase : std::uint8_t { kPreparation, kLoading, kDone };
const char* to_string(Phase phase);

// One progress sample, SI.
struct Progress {
  std::int64_t step = 0;
  Phase phase = Phase::kPreparation;
  double time = 0.0;                // s since the start
  double plate_displacement = 0.0;  // u_z, m (0 before loading)
  double plate_height = 0.0;        // h, m (0 before loading)
  double plate_force = 0.0;         // F on the top plate, N
  // The force the loading machine applies to the top plate under force control,
  // F(t) = loading.force_rate (t - t_loading), N; NaN under displacement control and before
  // loading. The plate's contact force (plate_force) falls to 0 when grains give way and
  // overshoots F(t) as the plate lands; the paper plots F(t).
  double applied_load = std::numeric_limits<double>::quiet_NaN();
  double plate_force_peak = 0.0;    // largest F since the previous sample, N
  double fracture_area = 0.0;       // A, m^2
  int fragments = 0;                // grains in the simulation
  int fragments_ever = 0;           // records, including split parents and removed pieces
  double kinetic_energy = 0.0;      // J
  int contacts = 0;
  int sweeps = 0;
  double residual = 0.0;
  double steps_per_second = 0.0;  // wall clock, over the last progress interval
  // The inertial number of the oedometric compression (inertial_number() below); NaN while
  // it is undefined: before loading, with no force on the top plate, without a side wall.
  double inertial_number = std::numeric_limits<double>::quiet_NaN();
  // Why the run ended (RunSummary::stop_reason); set on the last sample (phase done) only.
  std::string stop_reason;
};

// The inertial number of the oedometric compression (GDR MiDi 2004; da Cruz et al. 2005):
//   I = eps_dot d_mean sqrt(rho_s / P),  eps_dot = |v_plate| / h,  P = F_top / (pi R^2),
// the ratio of the time a grain takes to rearrange under the confining stress,
// d sqrt(rho_s / P), to the time of the imposed deformation, 1 / eps_dot. I < 1e-3 is the
// usual quasi-static regime. Arguments SI: plate speed m/s, plate height h m (above the bottom
// plate), top-plate force N, mean grain diameter m, solid density kg/m^3, cylinder radius m.
// NaN where it is undefined (never a division by zero): a force <= 0 (nothing pressed, or no
// plate), h <= 0, no side wall (R <= 0), no grains (d_mean <= 0), or a value that is not
// finite. Zero for a plate at rest under load.
double inertial_number(double plate_speed, double plate_height, double plate_force,
                       double mean_diameter, double density, double cylinder_radius);

// Fragment sizes at one moment: every piece present then (in the simulation or removed).
struct PsdSnapshot {
  std::string trigger;  // "height" or "load"
  double target = 0.0;  // the requested height (m) or load (N)
  Progress at;
  std::vector<double> diameters;  // m
  std::vector<double> volumes;    // m^3
};

// Contacts between grains at one load, for anisotropy, coordination and force networks.
struct NetworkSnapshot {
  double target_load = 0.0;  // N
  Progress at;
  struct Contact {
    int grain_a, grain_b;  // indices into the grain arrays below
    double normal[3];      // unit, from a to b
    double normal_force;   // N
  };
  std::vector<Contact> contacts;
  std::vector<double> diameters;  // m, per grain
  std::vector<int> generations;   // per grain
  std::vector<double> positions;  // m, x y z per grain
};

// Why a run ended (RunSummary::stop_reason, Simulation::stop_reason, the Job's stop_reason):
//   "height" "load" "strain" "time"  the scene's loading.stop condition of that name
//   "max_steps" "max_simulated_time"  the policy limits of loading.stop (always on)
//   "plate_at_bottom"                 the top plate reached the bottom plate
//   "no_grains"                       nothing left between the plates (every fragment left)
//   "cancelled"                       run() saw its cancel flag (not a Simulation state)
struct RunSummary {
  Progress final_state;
  std::string stop_reason;
  bool cancelled = false;
};

class Simulation {
 public:
  // Asked between grains while the scene is built (and by run() between steps): true ends the
  // building with FAILED_PRECONDITION "cancelled while building". Must be cheap and thread-safe.
  using StopRequested = std::function<bool()>;

  // Validates, budgets (scene_spec.h) and builds. Never throws for a valid scene: allocation
  // failure comes back as RESOURCE_EXHAUSTED.
  static Result<std::unique_ptr<Simulation>> create(const SceneSpec& scene,
                                                    const StopRequested& stop_requested = {});

  // One step. Returns the phase after it; an error if the solver broke down or the run outgrew
  // a budget (RESOURCE_EXHAUSTED naming it).
  Result<Phase> advance();

  using ProgressCallback = std::function<void(const Progress&)>;
  // Runs to the end (or until *cancel becomes true, checked between steps), calling `progress`
  // at every series sample.
  Result<RunSummary> run(const ProgressCallback& progress = {},
                         const std::atomic<bool>* cancel = nullptr);

  const SceneSpec& spec() const { return scene_; }
  // The effects this run simulates (stage_plan.h), decided once from the scene.
  const StagePlan& stage_plan() const { return plan_; }
  // Entries into the stages the plan can switch off. The gravity steps and the side-wall tests
  // count since this Simulation was created or restored; the rest are the run's totals.
  StageCounts stage_counts() const;
  Phase phase() const { return phase_; }
  // The engine's report of the last step (engine units; per-stage wall-clock times).
  const dynamics::StepReport& last_report() const { return last_report_; }
  Progress current() const;
  const std::vector<Progress>& series() const { return series_; }
  const std::vector<PsdSnapshot>& psd_snapshots() const { return psd_snapshots_; }
  const std::vector<NetworkSnapshot>& network_snapshots() const { return network_snapshots_; }
  const std::string& stop_reason() const { return stop_reason_; }
  // The load that loading.stop.load and the load snapshots compare, N: the applied F(t) under
  // force control, the plate's contact force under displacement control (load(), below).
  double current_load() const;
  // "relaxed" (kinetic energy below the threshold) or "max_time"; empty while preparing.
  const std::string& preparation_end() const { return preparation_end_; }
  // The fragment record, in SI (diameters m, volumes m^3); empty without fracture.
  std::vector<fracture::FragmentRecord> fragment_table() const;
  const dynamics::World& world() const { return *world_; }
  bool has_fracture_stage() const { return fracture_ != nullptr; }
  std::int64_t fracture_passes() const { return fracture_passes_; }
  // Frictional local solves so far (zero when every friction coefficient is zero).
  std::int64_t cone_solves() const { return cone_solves_; }
  // Steps whose contact solve ended at solver.max_sweeps without converging.
  std::int64_t sweep_cap_steps() const { return sweep_cap_steps_; }
  std::uint64_t state_hash() const;
  // The bytes the run's structures hold, estimated from their sizes (World::estimated_bytes,
  // the fragment records, the series and the snapshots); loading.stop.max_memory bounds it.
  std::int64_t estimated_bytes() const;

  std::vector<std::uint8_t> checkpoint() const;
  Status restore(const std::vector<std::uint8_t>& bytes);

 private:
  explicit Simulation(SceneSpec scene);
  Status build(const StopRequested& stop_requested);
  Status check_budgets(const dynamics::StepReport& report) const;
  // The step's counters, its report and the plate force.
  void count_step(const dynamics::StepReport& report);
  // Phase logic (phases.cpp).
  Status end_preparation_when_settled(const dynamics::StepReport& report);
  Status start_loading();
  void apply_fracture(std::int64_t step);
  void end_run_if(const std::optional<std::string>& reason);
  // The time step and stop rule of a phase (preparation protocol or solver), given to the
  // world, and the series interval in steps of that time step.
  Status apply_stepping(Phase phase);
  void record_outputs(const dynamics::StepReport& report);
  void record_psd(double height, double load);  // SI
  void record_networks(double load);            // N
  std::optional<std::string> stop_condition_met() const;
  std::optional<std::string> policy_limit_reached() const;
  double current_inertial_number() const;
  // The load that stop.load, outputs.psd_loads and outputs.network_loads compare (engine
  // units): under force control the load the machine applies, F(t), the paper's "applied
  // force"; under displacement control the top plate's contact force. A rigid plate's contact
  // force is the step's impulse over h: when grains give way it drops to 0, then overshoots F(t)
  // as the plate lands (37 kN at F(t) = 21 kN in a 100-grain bed). Compared with that, a
  // force-controlled run stopped, and took its snapshots, in such a spike.
  double load() const;
  PsdSnapshot psd_now(const std::string& trigger, double target) const;
  NetworkSnapshot network_now(double target_load) const;
  // The checkpoint's one field list (simulation_checkpoint.cpp), for a Saver or a Loader
  // (common/archive.h); Self is Simulation or const Simulation.
  template <typename Archive, typename Self>
  static void checkpoint_fields(Archive& ar, Self& sim);

  SceneSpec scene_;
  StagePlan plan_;
  std::unique_ptr<dynamics::World> world_;
  std::unique_ptr<fracture::Fracture> fracture_;
  Phase phase_ = Phase::kPreparation;
  double loading_start_time_ = 0.0;    // engine units
  double initial_plate_height_ = 0.0;  // engine units
  double plate_force_ = 0.0;           // engine units, last step
  dynamics::StepReport last_report_;
  std::int64_t series_every_ = 1000;
  std::int64_t fracture_passes_ = 0;
  double peak_kinetic_energy_ = 0.0;      // J, during preparation
  double peak_force_since_sample_ = 0.0;  // N
  std::int64_t cone_solves_ = 0;
  std::int64_t sweep_cap_steps_ = 0;
  std::int64_t gravity_steps_ = 0;    // since create or restore
  std::int64_t side_wall_tests_ = 0;  // since create or restore
  std::vector<std::uint8_t> psd_height_done_, psd_load_done_, network_done_;
  std::vector<Progress> series_;
  std::vector<PsdSnapshot> psd_snapshots_;
  std::vector<NetworkSnapshot> network_snapshots_;
  std::string stop_reason_;
  std::string preparation_end_;
  double last_progress_wall_ = 0.0;
  std::int64_t last_progress_step_ = 0;
};

}  // namespace crush::scene
