// Scene module: a whole crushing experiment, from its description to a finished run.
//
// SceneSpec is the engine's form of a scene (proto/crush/v1/scene.proto describes the same
// fields for files and the service; src/scene/scene_proto.cpp is the one place that
// translates between them). Values are SI with every default resolved. validate() checks
// every range and names the offending field by its path in the scene file ("grains.radius").
// The run loop (simulation.h) converts to the paper's non-dimensional units (units.h) and
// assembles only the stages the scene calls for.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "crush/common/result.h"
#include "crush/fracture/fracture.h"
#include "crush/scene/units.h"

namespace crush::scene {

struct GrainsSpec {
  int count = 1;                                     // [1, 100000]
  double radius = 0.025;                             // m, [1e-6, 1]
  double ratio_b = 0.9;                              // (0, 1]
  double ratio_c = 0.85;                             // (0, ratio_b]
  int vertex_count = 20;                             // [4, 1000]
  double size_spread = 0.0;                          // [0, 0.9]
  std::vector<std::vector<double>> explicit_grains;  // xyz triples, m
};

struct MaterialSpec {
  double density = 2500.0;      // kg/m^3, (0, 1e5]
  double grain_friction = 0.3;  // [0, 2]
  double wall_friction = 0.0;   // [0, 2]
};

struct FractureSpec {
  double compressive_strength = 20e6;  // Pa
  double tensile_strength = 10e6;      // Pa
  double shear_strength = 0.0;         // Pa; 0: = tensile
  double failure_probability = 0.6;
  bool draw_failure_probability = false;
  double reference_diameter = 0.05;  // m
  double weibull_modulus = 3.0;
  double beta = 1.0;
  int generation_limit = 1000;
  double min_diameter = 0.0;  // m
  fracture::BranchVector branch_vector = fracture::kDefaultBranchVector;
};

struct ContainerSpec {
  double cylinder_radius = 0.125;      // m; 0: no side wall
  std::optional<double> plate_height;  // m; none: just above the bed after preparation
};

struct PreparationSpec {
  bool deposit = true;
  double kinetic_energy_threshold = 1e-6;  // J
  double max_time = 5.0;                   // s
  // The preparation protocol; none: the loading's value (SolverSpec). Same ranges.
  std::optional<double> time_step;  // s
  std::optional<double> tolerance;
  std::optional<int> max_sweeps;
};

enum class LoadMode { kDisplacement, kForce };

struct StopSpec {
  std::optional<double> height;  // m
  std::optional<double> load;    // N
  std::optional<double> strain;  // u_z / h0
  std::optional<double> time;    // s of loading
  // Policy limits that end every run, whatever the physics does. A scene may raise them within
  // their ranges but never remove them (docs/reliability.md).
  std::int64_t max_steps = 10'000'000;  // steps, preparation included; [1, 1e9]
  double max_simulated_time = 1000.0;   // s since the start, preparation included; (0, 1e5]
  double max_memory = 4e9;  // bytes the run's structures may hold (estimated); [1e6, 6.4e10]
};

struct LoadingSpec {
  LoadMode mode = LoadMode::kDisplacement;
  double rate = 2.5e-4;     // m/s (displacement) or N/s (force)
  double plate_mass = 1.0;  // kg; displacement control [0, 1e6], force control (0, 1e6]
  double machine_stiffness = 1e8;  // N/m, [1e3, 1e12]; displacement control
  StopSpec stop;
};

enum class SolverAccelerationSpec { kNone, kNonsmoothConjugateGradient };

struct SolverSpec {
  double time_step = 5e-5;  // s, (0, 1e-2]
  double theta = 0.5;       // [0.5, 1]
  double tolerance = 1e-4;  // relative velocity residual, [1e-12, 0.1]
  int max_sweeps = 1000;    // [1, 100000]
  double relaxation = 1.0;  // (0, 2)
  int threads = 1;          // [1, 64]
  SolverAccelerationSpec acceleration = SolverAccelerationSpec::kNonsmoothConjugateGradient;
};

struct OutputsSpec {
  std::optional<double> series_interval;  // s; none: every 1000 steps
  std::vector<double> psd_heights;        // m
  std::vector<double> psd_loads;          // N
  std::vector<double> network_loads;      // N
  bool fragment_table = true;
  std::optional<double> snapshot_interval;  // s
};

struct SceneSpec {
  std::string name;
  std::uint64_t seed = 0;
  double gravity = units::kAcceleration;  // m/s^2 along -z, [0, 100]; 0: no gravity (the paper's g)
  GrainsSpec grains;
  MaterialSpec material;
  std::optional<FractureSpec> fracture;  // none: no fracture stage
  ContainerSpec container;
  PreparationSpec preparation;
  LoadingSpec loading;
  SolverSpec solver;
  OutputsSpec outputs;
};

// Resource budgets: what a scene may ask for before anything is allocated (validate() refuses
// a scene over one with RESOURCE_EXHAUSTED naming the field), and what a run may grow to (the
// run loop ends a run over one with RESOURCE_EXHAUSTED). docs/reliability.md lists them with
// the tests that show them.
namespace budget {
// grains.count x grains.vertex_count: points drawn and hulled while the scene is built.
inline constexpr std::int64_t kMaxGrainVertices = 2'000'000;
// Cells per layer of the lattice the grains are placed on, (2 R / (2.3 a_max) + 1)^2 with R the
// cylinder radius (or the square the grains need without a side wall) and a_max the largest
// half-axis: bounds the placement's time and memory.
inline constexpr std::int64_t kMaxPlacementCells = 1'000'000;
// Explicit grains: total points given.
inline constexpr std::int64_t kMaxExplicitPoints = 2'000'000;
// While running: grains in the simulation at once, fragment records ever, contacts in a step.
inline constexpr std::int64_t kMaxBodies = 200'000;
inline constexpr std::int64_t kMaxFragmentRecords = 1'000'000;
inline constexpr std::int64_t kMaxContacts = 4'000'000;
// Series samples kept in memory (and stored) per run.
inline constexpr std::int64_t kMaxSeriesSamples = 1'000'000;
}  // namespace budget

// The placement lattice's cells per layer for generated grains (see budget::kMaxPlacementCells);
// +inf when the spacing underflows. 0 for explicit grains.
double placement_cells_per_layer(const SceneSpec& scene);

// The fracture stage's settings in engine units (units.h) for a scene with a fracture block:
// the one place the scene's strengths and sizes are converted.
fracture::FractureSettings fracture_settings(const SceneSpec& scene);

// Every range of the schema; the first violation, as "field.path: must be ..., got ...".
// Ranges are INVALID_ARGUMENT, budgets RESOURCE_EXHAUSTED; cheap checks run before costly ones.
Status validate(const SceneSpec& scene);

}  // namespace crush::scene
