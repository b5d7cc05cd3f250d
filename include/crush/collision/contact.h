// Collision module: which bodies touch and where, for the contact solver.
//
// What it computes. Each step the dynamics asks for every pair of shapes whose gap is below the
// alert distance: one contact normal per pair (the common plane of Cundall 1988 / Nezami et al.
// 2004, or the wall's normal) and up to four contact points on it, each with its own gap
// (negative when the shapes overlap). One point for vertex-face, two for edge-face, up to four
// for face-face; polyhedra against the bottom and top plates (planes) and against the side wall
// (a cylinder seen from inside, where the farthest points of a convex grain from the axis are
// vertices).
//
// Conventions. The normal points from shape A to shape B; the gap is measured along it; a wall
// is always A. Points are in world coordinates, midway between the two surfaces. Each point
// carries a feature id, stable from step to step while the same features touch, so the solver
// can warm start from last step's impulse.
//
// Tolerances are relative to the shapes' sizes (fragments shrink by orders of magnitude).
//
// Dependency: geometry only.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "crush/geometry/convex_polyhedron.h"

namespace crush::collision {

using geometry::Vec3;

struct Aabb {
  Vec3 lo = Vec3::Zero();
  Vec3 hi = Vec3::Zero();

  bool overlaps(const Aabb& other) const {
    return (lo.array() <= other.hi.array()).all() && (other.lo.array() <= hi.array()).all();
  }
  Aabb inflated(double margin) const {
    return {lo - Vec3::Constant(margin), hi + Vec3::Constant(margin)};
  }
};

// A convex polyhedron placed in the world for this step: the body-frame shape's topology
// (faces, edges) with world-space vertices and face planes. Built once per body per step so that
// pair tests do not transform vertices again.
struct PosedPolyhedron {
  const geometry::ConvexPolyhedron* shape = nullptr;  // body-frame topology (not owned)
  std::vector<Vec3> vertices;                         // world, indexed as shape->vertices()
  std::vector<geometry::Plane> face_planes;           // world, indexed as shape->faces()
  Vec3 center = Vec3::Zero();                         // world position of the body origin
  double bounding_radius = 0.0;                       // max |vertex - center|
  Aabb box;

  void update(const geometry::ConvexPolyhedron& body_shape, const Eigen::Isometry3d& pose);
};

struct ContactPoint {
  Vec3 point = Vec3::Zero();  // world, midway between the surfaces
  double gap = 0.0;           // along the manifold normal; < 0 when overlapping
  // Stable id of the touching feature pair (e.g. vertex index of B against face index of A).
  std::uint64_t feature_id = 0;
};

struct ContactManifold {
  Vec3 normal = Vec3::UnitZ();  // unit, from A to B
  std::array<ContactPoint, 4> points{};
  int point_count = 0;

  std::span<const ContactPoint> active_points() const {
    return {points.data(), std::size_t(point_count)};
  }
};

// Alert distance as a fraction of the smaller shape's bounding radius: pairs closer than this
// produce contacts (gap anticipation lets the solver close them without overshoot).
struct NarrowPhaseSettings {
  double alert_fraction = 0.05;
};

}  // namespace crush::collision
