// Random grains of the paper (sec. 2.1, after Iliev et al. 2018): N vertices placed uniformly at
// random over the surface area of an ellipsoid with half-axes a >= b >= c along x, y, z, and
// their convex hull.
//
// Uniform over area, not over the parameter sphere: a point u drawn uniformly on the unit sphere
// (Marsaglia 1972) is mapped to x = (a u1, b u2, c u3) and accepted with probability
// g(u) / g_max, where g(u) = |(b c u1, a c u2, a b u3)| is the area scale factor of the map and
// g_max = a b. Only +, *, / and sqrt act on the raw random bits, so a seed gives the same grain
// on every machine.
#pragma once

#include "crush/common/random.h"
#include "crush/geometry/convex_polyhedron.h"

namespace crush::geometry {

struct EllipsoidGrainSpec {
  double a = 1.0;         // largest half-axis (length unit of the caller), > 0
  double b = 0.9;         // middle half-axis, 0 < b <= a
  double c = 0.85;        // smallest half-axis, 0 < c <= b
  int vertex_count = 20;  // points drawn on the surface, >= 4 (paper: not stated; default 20)
};

// Checks the spec (names the field and the allowed range on error).
Status validate(const EllipsoidGrainSpec& spec);

// A point uniformly distributed over the ellipsoid's surface area.
Vec3 sample_ellipsoid_surface(const EllipsoidGrainSpec& spec, Rng& rng);

// The hull of spec.vertex_count surface points. Redraws (a bounded number of times) if the
// points happen to be degenerate; the result is centred wherever the points fall (use
// body_frame() for the centroidal frame).
Result<ConvexPolyhedron> random_ellipsoid_grain(const EllipsoidGrainSpec& spec, Rng& rng);

// A rotation uniformly distributed over SO(3) (normalised point of the 4-ball, by rejection).
Eigen::Quaterniond random_rotation(Rng& rng);

}  // namespace crush::geometry
