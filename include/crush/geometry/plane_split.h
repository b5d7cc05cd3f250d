// Split of a convex polyhedron by a plane into two convex children and the cut polygon.
//
// The children are the hulls of the vertices on each side plus the points where edges cross the
// plane (vertices within the tolerance band of the plane go to both sides, snapped onto it).
// Near-duplicate points are merged by the hull. The cut polygon is the plane section, ordered
// counter-clockwise about the plane normal; its area is what a split adds to the fracture area
// A of the paper (sec. 2.2).
#pragma once

#include <vector>

#include "crush/geometry/convex_polyhedron.h"

namespace crush::geometry {

struct SplitTolerance {
  // Vertices within band * length_scale of the plane count as lying on it.
  double band = 1e-9;
  // A child with less than min_volume_fraction of the parent's volume is degenerate.
  double min_volume_fraction = 1e-9;
  HullTolerance hull;
};

struct SplitResult {
  ConvexPolyhedron behind;  // the side the plane normal points away from
  ConvexPolyhedron front;   // the side the plane normal points to
  std::vector<Vec3> cut_polygon;
  double cut_area = 0.0;
};

// Errors (kDegenerate): the plane misses or only touches the polyhedron; a child would be
// degenerate (too thin, too small); the cut polygon has fewer than three vertices.
Result<SplitResult> split(const ConvexPolyhedron& polyhedron, const Plane& plane,
                          const SplitTolerance& tolerance = {});

// Area of a planar polygon (vertices in order) by the vector-area formula.
double polygon_area(std::span<const Vec3> polygon);

}  // namespace crush::geometry
