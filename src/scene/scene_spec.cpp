#include "crush/scene/scene_spec.h"

#include <cmath>
#include <sstream>

#include "crush/dynamics/body.h"
#include "crush/geometry/convex_polyhedron.h"
#include "crush/scene/units.h"

namespace crush::scene {
namespace {

std::string format(double x) {
  std::ostringstream out;
  out << x;
  return out.str();
}

// Checks lo < x <= hi (open_low) or lo <= x <= hi.
Status check_range(const char* field, double x, double lo, double hi, bool open_low) {
  const bool ok = std::isfinite(x) && (open_low ? x > lo : x >= lo) && x <= hi;
  if (ok)
    return Status::Ok();
  return Error::invalid_argument(std::string(field) + ": must be in " + (open_low ? "(" : "[") +
                                 format(lo) + ", " + format(hi) + "], got " + format(x));
}

Error exhausted(const std::string& message) {
  return Error{ErrorCode::kResourceExhausted, message};
}

#define CRUSH_CHECK(expression)                  \
  do {                                           \
    if (Status status_ = (expression); !status_) \
      return status_;                            \
  } while (false)

}  // namespace

fracture::FractureSettings fracture_settings(const SceneSpec& scene) {
  const FractureSpec& f = *scene.fracture;
  fracture::FractureSettings fs;
  fs.compressive_strength = f.compressive_strength / units::kStress;
  fs.tensile_strength = f.tensile_strength / units::kStress;
  fs.shear_strength = f.shear_strength / units::kStress;
  fs.failure_probability = f.failure_probability;
  fs.draw_failure_probability = f.draw_failure_probability;
  fs.reference_diameter = f.reference_diameter / units::kLength;
  fs.weibull_modulus = f.weibull_modulus;
  fs.beta = f.beta;
  fs.generation_limit = f.generation_limit;
  fs.min_diameter = f.min_diameter / units::kLength;
  fs.branch_vector = f.branch_vector;
  fs.seed = scene.seed ^ 0x5deece66dULL;
  return fs;
}

double placement_cells_per_layer(const SceneSpec& s) {
  const GrainsSpec& g = s.grains;
  if (!g.explicit_grains.empty())
    return 0.0;
  const double a_max = g.radius * (1.0 + g.size_spread);
  const double spacing = 2.3 * a_max;
  const double radius = s.container.cylinder_radius;
  const double extent =
      radius > 0.0 ? radius : 0.5 * spacing * std::ceil(std::sqrt(static_cast<double>(g.count)));
  const double per_row = std::floor(2.0 * extent / spacing) + 1.0;
  // x + spacing == x: the lattice would never advance.
  if (!(spacing > 0.0) || !std::isfinite(per_row) || extent + spacing == extent)
    return INFINITY;
  return per_row * per_row;
}

Status validate(const SceneSpec& s) {
  if (s.name.size() > 1000) {
    return Error::invalid_argument("name: at most 1000 characters, got " +
                                   std::to_string(s.name.size()));
  }
  const GrainsSpec& g = s.grains;
  if (g.explicit_grains.empty()) {
    CRUSH_CHECK(check_range("grains.count", g.count, 1, 100000, false));
    CRUSH_CHECK(check_range("grains.radius", g.radius, 1e-6, 1.0, false));
    CRUSH_CHECK(check_range("grains.ratio_b", g.ratio_b, 0.0, 1.0, true));
    CRUSH_CHECK(check_range("grains.ratio_c", g.ratio_c, 0.0, g.ratio_b, true));
    CRUSH_CHECK(check_range("grains.vertex_count", g.vertex_count, 4, 1000, false));
    CRUSH_CHECK(check_range("grains.size_spread", g.size_spread, 0.0, 0.9, false));
    const std::int64_t vertices = static_cast<std::int64_t>(g.count) * g.vertex_count;
    if (vertices > budget::kMaxGrainVertices) {
      return exhausted("grains.count x grains.vertex_count: at most " +
                       std::to_string(budget::kMaxGrainVertices) + " vertices per scene, got " +
                       std::to_string(g.count) + " x " + std::to_string(g.vertex_count) + " = " +
                       std::to_string(vertices));
    }
  } else {
    std::int64_t points = 0;
    for (const auto& xyz : g.explicit_grains)
      points += static_cast<std::int64_t>(xyz.size() / 3);
    if (points > budget::kMaxExplicitPoints) {
      return exhausted("grains.explicit_grains: at most " +
                       std::to_string(budget::kMaxExplicitPoints) + " points in all, got " +
                       std::to_string(points));
    }
    for (std::size_t i = 0; i < g.explicit_grains.size(); ++i) {
      const auto& xyz = g.explicit_grains[i];
      const std::string field = "grains.explicit_grains[" + std::to_string(i) + "].xyz";
      if (xyz.size() < 12 || xyz.size() % 3 != 0) {
        return Error::invalid_argument(field +
                                       ": must hold at least 4 points (x, y, z each), got " +
                                       std::to_string(xyz.size()) + " numbers");
      }
      for (double x : xyz) {
        if (!std::isfinite(x) || std::abs(x) > 100.0) {
          return Error::invalid_argument(field + ": coordinates must be finite, |x| <= 100 m");
        }
      }
    }
  }
  // Before any other field: the budget that protects the process. A cylinder radius out of
  // its range is reported below.
  if (g.explicit_grains.empty() && std::isfinite(s.container.cylinder_radius) &&
      s.container.cylinder_radius >= 0.0 && s.container.cylinder_radius <= 10.0) {
    const double cells = placement_cells_per_layer(s);
    if (!(cells <= static_cast<double>(budget::kMaxPlacementCells))) {
      // The smallest radius for this container: floor(2 R / (2.3 a_max)) + 1 <= sqrt(budget).
      const double per_row = std::floor(std::sqrt(static_cast<double>(budget::kMaxPlacementCells)));
      const double smallest =
          s.container.cylinder_radius > 0.0
              ? 2.0 * s.container.cylinder_radius / (2.3 * (per_row - 1.0) * (1.0 + g.size_spread))
              : 0.0;
      return exhausted("grains.radius: the placement lattice would have " + format(cells) +
                       " cells per layer, at most " + std::to_string(budget::kMaxPlacementCells) +
                       " are allowed; with container.cylinder_radius " +
                       format(s.container.cylinder_radius) + " m, grains.radius must be at least " +
                       format(smallest) + " m, got " + format(g.radius));
    }
  }
  CRUSH_CHECK(check_range("gravity", s.gravity, 0.0, 100.0, false));
  CRUSH_CHECK(check_range("material.density", s.material.density, 0.0, 1e5, true));
  CRUSH_CHECK(check_range("material.grain_friction", s.material.grain_friction, 0.0, 2.0, false));
  CRUSH_CHECK(check_range("material.wall_friction", s.material.wall_friction, 0.0, 2.0, false));
  if (s.fracture) {
    const FractureSpec& f = *s.fracture;
    CRUSH_CHECK(
        check_range("fracture.compressive_strength", f.compressive_strength, 0.0, 1e10, true));
    CRUSH_CHECK(check_range("fracture.tensile_strength", f.tensile_strength, 0.0, 1e10, true));
    if (f.shear_strength != 0.0) {
      CRUSH_CHECK(check_range("fracture.shear_strength", f.shear_strength, 0.0, 1e10, true));
    }
    if (!(f.failure_probability > 0.0 && f.failure_probability < 1.0)) {
      return Error::invalid_argument("fracture.failure_probability: must be in (0, 1), got " +
                                     format(f.failure_probability));
    }
    CRUSH_CHECK(check_range("fracture.reference_diameter", f.reference_diameter, 0.0, 10.0, true));
    CRUSH_CHECK(check_range("fracture.weibull_modulus", f.weibull_modulus, 0.0, 100.0, true));
    CRUSH_CHECK(check_range("fracture.beta", f.beta, 0.0, 10.0, false));
    CRUSH_CHECK(check_range("fracture.generation_limit", f.generation_limit, 0, 1000, false));
    CRUSH_CHECK(check_range("fracture.min_diameter", f.min_diameter, 0.0, 10.0, false));
    if (g.explicit_grains.empty()) {
      CRUSH_CHECK(check_range("fracture.min_diameter", f.min_diameter, 0.0, g.radius, false));
    }
    // A value in range in SI can underflow to 0 in engine units (5e-324 Pa / 612.5 Pa).
    if (Status engine = fracture::validate(fracture_settings(s)); !engine) {
      return Error::invalid_argument("fracture." + engine.error().message +
                                     " in engine units (the SI value underflows)");
    }
  }
  CRUSH_CHECK(
      check_range("container.cylinder_radius", s.container.cylinder_radius, 0.0, 10.0, false));
  if (s.container.cylinder_radius > 0.0 && g.explicit_grains.empty() &&
      s.container.cylinder_radius < 1.2 * g.radius * (1.0 + g.size_spread)) {
    return Error::invalid_argument(
        "container.cylinder_radius: must be 0 (no wall) or larger than "
        "the grains, at least " +
        format(1.2 * g.radius * (1.0 + g.size_spread)) + " m");
  }
  if (s.container.plate_height) {
    CRUSH_CHECK(check_range("container.plate_height", *s.container.plate_height, 0.0, 100.0, true));
  }
  CRUSH_CHECK(check_range("preparation.kinetic_energy_threshold",
                          s.preparation.kinetic_energy_threshold, 0.0, 1e3, true));
  CRUSH_CHECK(check_range("preparation.max_time", s.preparation.max_time, 0.0, 1000.0, true));
  const LoadingSpec& l = s.loading;
  if (l.mode == LoadMode::kDisplacement) {
    CRUSH_CHECK(check_range("loading.displacement_rate", l.rate, 1e-9, 10.0, false));
    CRUSH_CHECK(check_range("loading.machine_stiffness", l.machine_stiffness, 1e3, 1e12, false));
  } else {
    CRUSH_CHECK(check_range("loading.force_rate", l.rate, 1e-6, 1e9, false));
  }
  CRUSH_CHECK(check_range("loading.plate_mass", l.plate_mass, 0.0, 1e6,
                          l.mode == LoadMode::kForce));
  const StopSpec& stop = l.stop;
  if (!stop.height && !stop.load && !stop.strain && !stop.time) {
    return Error::invalid_argument(
        "loading.stop: at least one of height, load, strain, time is required");
  }
  if (stop.height) {
    CRUSH_CHECK(check_range("loading.stop.height", *stop.height, 0.0, 100.0, true));
    if (s.container.plate_height && *stop.height >= *s.container.plate_height) {
      return Error::invalid_argument("loading.stop.height: must be below container.plate_height (" +
                                     format(*s.container.plate_height) +
                                     " m), or the plate would never reach it; got " +
                                     format(*stop.height));
    }
  }
  if (stop.load)
    CRUSH_CHECK(check_range("loading.stop.load", *stop.load, 0.0, 1e9, true));
  if (stop.strain) {
    if (!(*stop.strain > 0.0 && *stop.strain < 1.0)) {
      return Error::invalid_argument("loading.stop.strain: must be in (0, 1), got " +
                                     format(*stop.strain));
    }
  }
  if (stop.time)
    CRUSH_CHECK(check_range("loading.stop.time", *stop.time, 0.0, 1e5, true));
  CRUSH_CHECK(
      check_range("loading.stop.max_steps", static_cast<double>(stop.max_steps), 1.0, 1e9, false));
  CRUSH_CHECK(
      check_range("loading.stop.max_simulated_time", stop.max_simulated_time, 0.0, 1e5, true));
  CRUSH_CHECK(check_range("loading.stop.max_memory", stop.max_memory, 1e6, 6.4e10, false));
  // The stepping ranges, shared by the loading (solver.*) and the preparation protocol.
  const auto check_stepping = [](const std::string& prefix, std::optional<double> time_step,
                                 std::optional<double> tolerance,
                                 std::optional<int> max_sweeps) -> Status {
    if (time_step)
      CRUSH_CHECK(check_range((prefix + "time_step").c_str(), *time_step, 1e-8, 1e-2, false));
    if (tolerance)
      CRUSH_CHECK(check_range((prefix + "tolerance").c_str(), *tolerance, 1e-12, 0.1, false));
    if (max_sweeps)
      CRUSH_CHECK(check_range((prefix + "max_sweeps").c_str(), *max_sweeps, 1, 100000, false));
    return Status::Ok();
  };
  CRUSH_CHECK(check_stepping("solver.", s.solver.time_step, s.solver.tolerance,
                             s.solver.max_sweeps));
  CRUSH_CHECK(check_stepping("preparation.", s.preparation.time_step, s.preparation.tolerance,
                             s.preparation.max_sweeps));
  CRUSH_CHECK(check_range("solver.theta", s.solver.theta, 0.5, 1.0, false));
  CRUSH_CHECK(check_range("solver.threads", s.solver.threads, 1, 64, false));
  if (!(s.solver.relaxation > 0.0 && s.solver.relaxation < 2.0)) {
    return Error::invalid_argument("solver.relaxation: must be in (0, 2), got " +
                                   format(s.solver.relaxation));
  }
  if (s.outputs.series_interval) {
    CRUSH_CHECK(check_range("outputs.series_interval", *s.outputs.series_interval, 0.0, 1e5, true));
  }
  for (std::size_t i = 0; i < s.outputs.psd_heights.size(); ++i) {
    const std::string field = "outputs.psd_heights[" + std::to_string(i) + "]";
    CRUSH_CHECK(check_range(field.c_str(), s.outputs.psd_heights[i], 0.0, 100.0, true));
    if (s.container.plate_height && s.outputs.psd_heights[i] >= *s.container.plate_height) {
      return Error::invalid_argument(field + ": must be below container.plate_height (" +
                                     format(*s.container.plate_height) + " m), got " +
                                     format(s.outputs.psd_heights[i]));
    }
  }
  for (std::size_t i = 0; i < s.outputs.psd_loads.size(); ++i) {
    const std::string field = "outputs.psd_loads[" + std::to_string(i) + "]";
    CRUSH_CHECK(check_range(field.c_str(), s.outputs.psd_loads[i], 0.0, 1e9, true));
  }
  for (std::size_t i = 0; i < s.outputs.network_loads.size(); ++i) {
    const std::string field = "outputs.network_loads[" + std::to_string(i) + "]";
    CRUSH_CHECK(check_range(field.c_str(), s.outputs.network_loads[i], 0.0, 1e9, true));
  }
  if (s.outputs.snapshot_interval) {
    CRUSH_CHECK(
        check_range("outputs.snapshot_interval", *s.outputs.snapshot_interval, 0.0, 1e5, true));
  }
  // Last, as the costliest: every explicit grain must make a body exactly as the run will make
  // it (same units, same hull, same mass properties), so the service refuses at CreateStudy
  // what `crushd run` refuses at once.
  for (std::size_t i = 0; i < g.explicit_grains.size(); ++i) {
    const auto& xyz = g.explicit_grains[i];
    std::vector<Eigen::Vector3d> points;
    for (std::size_t k = 0; k + 2 < xyz.size(); k += 3) {
      points.emplace_back(xyz[k] / units::kLength, xyz[k + 1] / units::kLength,
                          xyz[k + 2] / units::kLength);
    }
    const std::string field = "grains.explicit_grains[" + std::to_string(i) + "]";
    Result<geometry::ConvexPolyhedron> hull = geometry::ConvexPolyhedron::hull(points);
    if (!hull)
      return Error::invalid_argument(field + ": " + hull.error().message);
    Result<dynamics::Body> body = dynamics::make_grain(*hull, s.material.density / units::kDensity);
    if (!body)
      return Error::invalid_argument(field + ": " + body.error().message);
  }
  return Status::Ok();
}

}  // namespace crush::scene
