// Mass properties of a convex polyhedron by tetrahedral decomposition.
//
// Each face is fanned into triangles, each triangle with a reference point inside the polyhedron
// forms a tetrahedron, and the volume, first moment and second-moment (covariance) tensor of the
// tetrahedra are summed exactly (no quadrature). The covariance C = integral of x x^T dV of a
// tetrahedron with one vertex at the origin and edge vectors A = [a b c] is
// det(A)/120 * A S A^T, S = [[2,1,1],[1,2,1],[1,1,2]] (Tonon, J. Math. Stat. 1 (2004); Blow &
// Binstock, "How to find the inertia tensor (or other mass properties) of a 3D solid body
// represented by a triangle mesh", 2004). The inertia tensor is I = tr(C) Id - C.
#pragma once

#include "crush/geometry/convex_polyhedron.h"

namespace crush::geometry {

struct MassProperties {
  double volume = 0.0;
  Vec3 centroid = Vec3::Zero();
  // Inertia tensor about the centroid per unit density (m^5 in SI; multiply by density).
  Mat3 inertia = Mat3::Zero();
  // Principal moments per unit density, ascending: moments[0] is about the longest direction.
  Vec3 principal_moments = Vec3::Zero();
  // Principal axes as columns in the order of principal_moments; a right-handed rotation.
  Mat3 principal_axes = Mat3::Identity();
};

MassProperties mass_properties(const ConvexPolyhedron& polyhedron);

// The body frame of the paper: origin at the centroid, axes along the principal axes.
// body_to_world maps body coordinates to the polyhedron's current coordinates.
struct BodyFrame {
  Eigen::Isometry3d body_to_world = Eigen::Isometry3d::Identity();
  ConvexPolyhedron shape_in_body;  // the polyhedron in body coordinates
  MassProperties mass_in_body;     // centroid 0, inertia diagonal
};

BodyFrame body_frame(const ConvexPolyhedron& polyhedron);

// Extents of the polyhedron along its principal axes, sorted ascending (the paper's a <= b <= c
// for aspect ratios; the split plane's lambda = extents[0] / extents[2]).
Vec3 principal_extents(const ConvexPolyhedron& polyhedron, const MassProperties& mass);

}  // namespace crush::geometry
