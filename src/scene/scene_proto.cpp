#include "crush/scene_io/scene_proto.h"

#include <algorithm>
#include <fstream>
#include <sstream>

#include "crush/scene_io/scene_file.h"
#include "crush/scene/scene_json.h"

namespace crush::scene {

Result<SceneSpec> from_proto(const crush::v1::Scene& p) {
  SceneSpec s;
  s.name = p.name();
  s.seed = p.seed();
  if (p.has_gravity())
    s.gravity = p.gravity();
  const auto& g = p.grains();
  if (g.has_count())
    s.grains.count = static_cast<int>(std::min<std::uint32_t>(g.count(), 1u << 30));
  if (g.has_radius())
    s.grains.radius = g.radius();
  if (g.has_ratio_b())
    s.grains.ratio_b = g.ratio_b();
  if (g.has_ratio_c())
    s.grains.ratio_c = g.ratio_c();
  if (g.has_vertex_count()) {
    s.grains.vertex_count = static_cast<int>(std::min<std::uint32_t>(g.vertex_count(), 1u << 30));
  }
  if (g.has_size_spread())
    s.grains.size_spread = g.size_spread();
  for (const auto& grain : g.explicit_grains()) {
    s.grains.explicit_grains.emplace_back(grain.xyz().begin(), grain.xyz().end());
  }
  const auto& m = p.material();
  if (m.has_density())
    s.material.density = m.density();
  if (m.has_grain_friction())
    s.material.grain_friction = m.grain_friction();
  if (m.has_wall_friction())
    s.material.wall_friction = m.wall_friction();
  if (p.has_fracture()) {
    const auto& f = p.fracture();
    FractureSpec fracture;
    if (f.has_compressive_strength())
      fracture.compressive_strength = f.compressive_strength();
    if (f.has_tensile_strength())
      fracture.tensile_strength = f.tensile_strength();
    if (f.has_shear_strength())
      fracture.shear_strength = f.shear_strength();
    if (f.has_failure_probability())
      fracture.failure_probability = f.failure_probability();
    if (f.has_draw_failure_probability()) {
      fracture.draw_failure_probability = f.draw_failure_probability();
    }
    if (f.has_reference_diameter())
      fracture.reference_diameter = f.reference_diameter();
    if (f.has_weibull_modulus())
      fracture.weibull_modulus = f.weibull_modulus();
    if (f.has_beta())
      fracture.beta = f.beta();
    if (f.has_generation_limit()) {
      fracture.generation_limit =
          static_cast<int>(std::min<std::uint32_t>(f.generation_limit(), 1u << 30));
    }
    if (f.has_min_diameter())
      fracture.min_diameter = f.min_diameter();
    switch (f.branch_vector()) {
      case crush::v1::Fracture::BRANCH_VECTOR_UNSPECIFIED:
        break;  // FractureSpec's default
      case crush::v1::Fracture::CENTRE_TO_CENTRE:
        fracture.branch_vector = crush::fracture::BranchVector::kCentreToCentre;
        break;
      case crush::v1::Fracture::CENTROID_TO_CONTACT:
        fracture.branch_vector = crush::fracture::BranchVector::kCentroidToContact;
        break;
      default:
        return Error::invalid_argument(
            "fracture.branch_vector: must be CENTRE_TO_CENTRE or CENTROID_TO_CONTACT, got " +
            std::to_string(static_cast<int>(f.branch_vector())));
    }
    if (f.has_shear_strength() && f.shear_strength() == 0.0) {
      return Error::invalid_argument("fracture.shear_strength: must be in (0, 1e10], got 0");
    }
    s.fracture = fracture;
  }
  const auto& c = p.container();
  if (c.has_cylinder_radius())
    s.container.cylinder_radius = c.cylinder_radius();
  if (c.has_plate_height())
    s.container.plate_height = c.plate_height();
  const auto& prep = p.preparation();
  if (prep.has_deposit())
    s.preparation.deposit = prep.deposit();
  if (prep.has_kinetic_energy_threshold()) {
    s.preparation.kinetic_energy_threshold = prep.kinetic_energy_threshold();
  }
  if (prep.has_max_time())
    s.preparation.max_time = prep.max_time();
  if (prep.has_time_step())
    s.preparation.time_step = prep.time_step();
  if (prep.has_tolerance())
    s.preparation.tolerance = prep.tolerance();
  if (prep.has_max_sweeps()) {
    s.preparation.max_sweeps =
        static_cast<int>(std::min<std::uint32_t>(prep.max_sweeps(), 1u << 30));
  }
  const auto& l = p.loading();
  switch (l.mode_case()) {
    case crush::v1::Loading::kDisplacementRate:
      s.loading.mode = LoadMode::kDisplacement;
      s.loading.rate = l.displacement_rate();
      break;
    case crush::v1::Loading::kForceRate:
      s.loading.mode = LoadMode::kForce;
      s.loading.rate = l.force_rate();
      break;
    case crush::v1::Loading::MODE_NOT_SET:
      return Error::invalid_argument(
          "loading: one of displacement_rate (m/s) or force_rate (N/s) is required");
  }
  if (l.has_plate_mass())
    s.loading.plate_mass = l.plate_mass();
  if (l.has_machine_stiffness())
    s.loading.machine_stiffness = l.machine_stiffness();
  const auto& stop = l.stop();
  if (stop.has_height())
    s.loading.stop.height = stop.height();
  if (stop.has_load())
    s.loading.stop.load = stop.load();
  if (stop.has_strain())
    s.loading.stop.strain = stop.strain();
  if (stop.has_time())
    s.loading.stop.time = stop.time();
  if (stop.has_max_steps()) {
    s.loading.stop.max_steps =
        static_cast<std::int64_t>(std::min<std::uint64_t>(stop.max_steps(), 1ULL << 62));
  }
  if (stop.has_max_simulated_time())
    s.loading.stop.max_simulated_time = stop.max_simulated_time();
  if (stop.has_max_memory())
    s.loading.stop.max_memory = stop.max_memory();
  const auto& solver = p.solver();
  if (solver.has_time_step())
    s.solver.time_step = solver.time_step();
  if (solver.has_theta())
    s.solver.theta = solver.theta();
  if (solver.has_tolerance())
    s.solver.tolerance = solver.tolerance();
  if (solver.has_max_sweeps()) {
    s.solver.max_sweeps = static_cast<int>(std::min<std::uint32_t>(solver.max_sweeps(), 1u << 30));
  }
  if (solver.has_threads())
    s.solver.threads = static_cast<int>(std::min<std::uint32_t>(solver.threads(), 1u << 30));
  if (solver.has_relaxation())
    s.solver.relaxation = solver.relaxation();
  if (solver.has_acceleration()) {
    switch (solver.acceleration()) {
      case crush::v1::SOLVER_ACCELERATION_NONE:
        s.solver.acceleration = SolverAccelerationSpec::kNone;
        break;
      case crush::v1::SOLVER_ACCELERATION_UNSPECIFIED:
      case crush::v1::SOLVER_ACCELERATION_NNCG:
        s.solver.acceleration = SolverAccelerationSpec::kNonsmoothConjugateGradient;
        break;
      default:
        return Error::invalid_argument("solver.acceleration: must be NONE or NNCG");
    }
  }
  const auto& o = p.outputs();
  if (o.has_series_interval())
    s.outputs.series_interval = o.series_interval();
  s.outputs.psd_heights.assign(o.psd_heights().begin(), o.psd_heights().end());
  s.outputs.psd_loads.assign(o.psd_loads().begin(), o.psd_loads().end());
  s.outputs.network_loads.assign(o.network_loads().begin(), o.network_loads().end());
  if (o.has_fragment_table())
    s.outputs.fragment_table = o.fragment_table();
  if (o.has_snapshot_interval())
    s.outputs.snapshot_interval = o.snapshot_interval();
  if (Status valid = validate(s); !valid)
    return valid.error();
  return s;
}

Result<SceneSpec> parse_scene_json(std::string_view json) {
  Result<crush::v1::Scene> scene = parse_scene_message(json);
  if (!scene)
    return scene.error();
  return from_proto(*scene);
}

Result<SceneSpec> load_scene_file(const std::string& path) {
  std::ifstream file(path);
  if (!file)
    return Error::invalid_argument("scene file: cannot open " + path);
  std::ostringstream text;
  text << file.rdbuf();
  Result<SceneSpec> scene = parse_scene_json(text.str());
  if (!scene)
    return Error::invalid_argument(path + ": " + scene.error().message);
  return scene;
}

}  // namespace crush::scene
