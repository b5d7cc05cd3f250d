// Minimal enclosing sphere of a point set (CGAL Min_sphere_of_spheres_d, Fischer & Gaertner's
// algorithm; exact up to the floating-point square root). Its diameter is the grain diameter d
// of the paper, used for the Weibull size effect and for the PSD.
#pragma once

#include <span>

#include "crush/geometry/convex_polyhedron.h"

namespace crush::geometry {

struct Sphere {
  Vec3 center = Vec3::Zero();
  double radius = 0.0;
};

Sphere min_enclosing_sphere(std::span<const Vec3> points);

inline double diameter(const ConvexPolyhedron& polyhedron) {
  return 2.0 * min_enclosing_sphere(polyhedron.vertices()).radius;
}

}  // namespace crush::geometry
