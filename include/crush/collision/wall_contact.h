// Contacts of a posed polyhedron with the container's walls.
//
// Plates are planes; the normal of the returned manifold is the plate's normal (pointing into
// the container, from the wall A to the grain B), one point per vertex closer than the alert
// distance, at most four kept (the deepest, then those spanning the largest area). The side wall
// is a vertical cylinder seen from inside: the points of a convex grain farthest from the axis
// are vertices, so each vertex within the alert distance of the wall is a contact with its own
// radial normal (one single-point manifold each, at most four, deepest first).
#pragma once

#include <optional>
#include <vector>

#include "crush/collision/contact.h"

namespace crush::collision {

std::optional<ContactManifold> collide_with_plane(const geometry::Plane& wall,
                                                  const PosedPolyhedron& body,
                                                  double alert_distance);

struct CylinderWall {
  double axis_x = 0.0;  // the axis is the vertical line through (axis_x, axis_y)
  double axis_y = 0.0;
  double radius = 1.0;  // > 0
};

// Appends up to four single-point manifolds to `out`; returns how many it appended.
int collide_with_cylinder(const CylinderWall& wall, const PosedPolyhedron& body,
                          double alert_distance, std::vector<ContactManifold>& out);

}  // namespace crush::collision
