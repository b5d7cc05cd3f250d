// Scene module: a whole crushing experiment, from its description to a finished run.
//
// SceneSpec is the engine's form of a scene (proto/crush/v1/scene.proto describes the same
// fields for files and the service; src/scene/proto_translation.cpp is the one place that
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

namespace crush::scene {

struct GrainsSpec {
  int count = 1;                                     // [1, 100000]
  double radius = 0.025;                             // m, (0, 1]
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
};

enum class LoadMode { kDisplacement, kForce };

struct StopSpec {
  std::optional<double> height;  // m
  std::optional<double> load;    // N
  std::optional<double> strain;  // u_z / h0
  std::optional<double> time;    // s of loading
};

struct LoadingSpec {
  LoadMode mode = LoadMode::kDisplacement;
  double rate = 2.5e-4;     // m/s (displacement) or N/s (force)
  double plate_mass = 1.0;  // kg
  StopSpec stop;
};

struct SolverSpec {
  double time_step = 5e-5;  // s
  double theta = 0.5;
  double tolerance = 1e-4;
  int max_sweeps = 1000;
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
  GrainsSpec grains;
  MaterialSpec material;
  std::optional<FractureSpec> fracture;  // none: no fracture stage
  ContainerSpec container;
  PreparationSpec preparation;
  LoadingSpec loading;
  SolverSpec solver;
  OutputsSpec outputs;
};

// Every range of the schema; the first violation, as "field.path: must be ..., got ...".
Status validate(const SceneSpec& scene);

}  // namespace crush::scene
