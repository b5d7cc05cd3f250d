#include "crush/geometry/grain_generator.h"

#include <cmath>
#include <string>
#include <vector>

namespace crush::geometry {

Status validate(const EllipsoidGrainSpec& spec) {
  auto finite_positive = [](double x) { return std::isfinite(x) && x > 0.0; };
  if (!finite_positive(spec.a))
    return Error::invalid_argument("a: must be finite and > 0");
  if (!finite_positive(spec.b) || spec.b > spec.a) {
    return Error::invalid_argument("b: must be in (0, a]");
  }
  if (!finite_positive(spec.c) || spec.c > spec.b) {
    return Error::invalid_argument("c: must be in (0, b]");
  }
  if (spec.vertex_count < 4 || spec.vertex_count > 100000) {
    return Error::invalid_argument("vertex_count: must be in [4, 100000], got " +
                                   std::to_string(spec.vertex_count));
  }
  return Status::Ok();
}

Vec3 sample_ellipsoid_surface(const EllipsoidGrainSpec& spec, Rng& rng) {
  const double area_scale_max = spec.a * spec.b;
  while (true) {
    // Marsaglia (1972): uniform on the unit sphere from a point of the unit disc.
    const double x1 = rng.uniform(-1.0, 1.0);
    const double x2 = rng.uniform(-1.0, 1.0);
    const double s = x1 * x1 + x2 * x2;
    if (s >= 1.0)
      continue;
    const double root = 2.0 * std::sqrt(1.0 - s);
    const Vec3 u(x1 * root, x2 * root, 1.0 - 2.0 * s);
    const double area_scale =
        Vec3(spec.b * spec.c * u.x(), spec.a * spec.c * u.y(), spec.a * spec.b * u.z()).norm();
    if (rng.uniform() * area_scale_max <= area_scale) {
      return {spec.a * u.x(), spec.b * u.y(), spec.c * u.z()};
    }
  }
}

Result<ConvexPolyhedron> random_ellipsoid_grain(const EllipsoidGrainSpec& spec, Rng& rng) {
  if (Status valid = validate(spec); !valid)
    return valid.error();
  constexpr int kMaxAttempts = 100;
  Error last_error = Error::degenerate("no attempt made");
  for (int attempt = 0; attempt < kMaxAttempts; ++attempt) {
    std::vector<Vec3> points(spec.vertex_count);
    for (Vec3& p : points)
      p = sample_ellipsoid_surface(spec, rng);
    Result<ConvexPolyhedron> grain = ConvexPolyhedron::hull(points);
    if (grain)
      return grain;
    last_error = grain.error();
  }
  return Error::degenerate("no valid hull in " + std::to_string(kMaxAttempts) +
                           " draws: " + last_error.message);
}

Eigen::Quaterniond random_rotation(Rng& rng) {
  while (true) {
    const Eigen::Vector4d q(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0),
                            rng.uniform(-1.0, 1.0));
    const double s = q.squaredNorm();
    if (s > 1e-6 && s <= 1.0) {
      const Eigen::Vector4d unit = q / std::sqrt(s);
      return Eigen::Quaterniond(unit[0], unit[1], unit[2], unit[3]);
    }
  }
}

}  // namespace crush::geometry
