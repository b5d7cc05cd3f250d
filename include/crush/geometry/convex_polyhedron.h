// Geometry kernel: convex polyhedra in double precision.
//
// What it computes. A grain of the paper (Iliev, Wittel, Herrmann, sec. 2.1) is a convex
// polyhedron given by its vertices and a list of faces. This module builds such polyhedra as
// convex hulls of point sets (CGAL's convex_hull_3 with exact predicates), merges coplanar hull
// triangles into polygonal faces, and answers the questions the rest of the engine asks of a
// grain: face planes and edges (collision), mass properties and the principal body frame
// (dynamics), the diameter of the minimal enclosing sphere and the principal extents (fracture,
// analysis), and the split by a plane into two convex children (fracture, sec. 2.2).
//
// Invariants of every ConvexPolyhedron that a factory returns:
//  - at least 4 vertices, no two closer than the merge tolerance;
//  - faces are convex polygons listed counter-clockwise seen from outside, so that the
//    right-hand normal of each face points outwards; no three consecutive face vertices are
//    collinear and every vertex belongs to at least three faces;
//  - every edge is shared by exactly two faces in opposite directions (closed, 2-manifold);
//  - every vertex lies on or behind every face plane (convex), the volume is positive and
//    V - E + F = 2.
//
// Tolerances. Fragments shrink by orders of magnitude, so every tolerance is relative to the
// polyhedron's length scale (the diagonal of its axis-aligned bounding box), never absolute.
//
// CGAL stays inside src/geometry: no public header includes it.
#pragma once

#include <span>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "crush/common/result.h"

namespace crush::geometry {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// Oriented plane {x : normal . x = offset}; normal is a unit vector.
struct Plane {
  Vec3 normal = Vec3::UnitZ();
  double offset = 0.0;

  static Plane through(const Vec3& point, const Vec3& normal);
  // Positive in front of the plane (on the side the normal points to).
  double signed_distance(const Vec3& x) const { return normal.dot(x) - offset; }
};

struct Edge {
  int from = 0;  // vertex index; the edge runs from -> to in face `left_face`
  int to = 0;
  int left_face = 0;   // the face that lists from -> to
  int right_face = 0;  // the face that lists to -> from
};

// Relative tolerances used when building a hull. Defaults suit grains and their fragments.
struct HullTolerance {
  // Points closer than merge * length_scale are merged into one vertex.
  double merge = 1e-9;
  // Hull triangles whose vertices lie within planarity * length_scale of a common plane are
  // merged into one polygonal face.
  double planarity = 1e-10;
  // A point set whose thickness (smallest extent across its best plane) is below
  // thickness * length_scale is rejected as coplanar.
  double thickness = 1e-9;
};

class ConvexPolyhedron {
 public:
  // Convex hull of the points. Errors (kDegenerate or kInvalidArgument): fewer than 4 distinct
  // points, collinear or coplanar points, non-finite coordinates.
  static Result<ConvexPolyhedron> hull(std::span<const Vec3> points,
                                       const HullTolerance& tolerance = {});

  // A polyhedron from its vertices and faces as written by vertices() and faces() (e.g. from a
  // checkpoint); validated. Bitwise the same derived data as the original.
  static Result<ConvexPolyhedron> from_faces(std::vector<Vec3> vertices,
                                             std::vector<std::vector<int>> faces);

  // Axis-aligned box centred at the origin with full edge lengths (lx, ly, lz) > 0.
  static Result<ConvexPolyhedron> box(double lx, double ly, double lz);

  const std::vector<Vec3>& vertices() const { return vertices_; }
  // Faces as vertex indices, counter-clockwise seen from outside.
  const std::vector<std::vector<int>>& faces() const { return faces_; }
  const std::vector<Plane>& face_planes() const { return face_planes_; }
  const std::vector<Edge>& edges() const { return edges_; }

  // Diagonal of the axis-aligned bounding box: the reference length of relative tolerances.
  double length_scale() const { return length_scale_; }
  double volume() const;
  // Euler characteristic V - E + F (2 for a valid polyhedron).
  int euler_characteristic() const;

  // Full check of the class invariants above; says which one fails.
  Status validate(const HullTolerance& tolerance = {}) const;

  // The same shape moved by a rigid transform.
  ConvexPolyhedron transformed(const Eigen::Isometry3d& transform) const;
  // The support point: a vertex maximising direction . x.
  int support_vertex(const Vec3& direction) const;

 private:
  ConvexPolyhedron() = default;
  void rebuild_derived();  // face planes, edges and length scale from vertices_ and faces_
  void make_canonical();   // vertex and face order independent of how the hull was built

  std::vector<Vec3> vertices_;
  std::vector<std::vector<int>> faces_;
  std::vector<Plane> face_planes_;
  std::vector<Edge> edges_;
  double length_scale_ = 0.0;
};

}  // namespace crush::geometry
