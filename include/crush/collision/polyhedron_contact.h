// Narrow phase between two convex polyhedra: the common plane and its contact points.
//
// Method. The common plane of Cundall (1988), found as Nezami et al. (2004, "A fast contact
// detection algorithm for 3-D discrete element method") do, by the separating-axis test over a
// finite set of candidate normals (Ericson, "Real-Time Collision Detection", 5.2.1 and 5.5;
// Gregorius, "The Separating Axis Test between Convex Polyhedra", GDC 2013):
//  - the face normals of A and of B;
//  - the cross products of an edge of A with an edge of B, kept only when the two edges form a
//    face of the Minkowski difference (Gregorius' Gauss-map test: the arcs of the two edges'
//    face normals cross on the unit sphere); then the edges are the supporting features along
//    the axis and the separation is the distance of their supporting planes, O(1) per pair.
// Along a unit axis n oriented from A to B the separation is min_{v in B} n.v - max_{v in A} n.v.
// The common plane's normal is the axis of largest separation (for overlapping shapes, the axis
// of least penetration). The test stops at the first axis whose separation exceeds the alert
// distance. Face axes are preferred to edge axes, faces of A to faces of B, and last step's
// normal to any other, each by a small tolerance relative to the shapes' size, so that a resting
// contact keeps its reference face and its feature ids from step to step.
//
// Contact points (Sutherland & Hodgman 1974 polygon clipping; as Box2D and Jolt's
// ManifoldBetweenTwoFaces do):
//  - face axis: the face is the reference face; the incident face is the face of the other body,
//    among those around its support vertex along -n, most anti-parallel to n. The incident
//    polygon is clipped against the side planes of the reference face (Sutherland-Hodgman);
//    clipped points whose height above the reference plane is below the alert distance are
//    contacts, placed midway between the point and its projection on the plane, gap = height.
//    A vertex-face contact is the case where only the incident vertex stays within the band.
//    More than four points are reduced to four: the deepest, the farthest from it, then greedily
//    the point adding the most area (as Jolt's PruneContactPoints).
//  - edge-edge axis: one point, midway between the closest points of the two edge segments
//    (Ericson 5.1.9), gap = the separation.
// The manifold normal always points from A to B, whichever body holds the reference face.
//
// Feature ids (for warm starting) pack: the reference kind (face of A, face of B, edge pair),
// the reference face index, and the clip point's identity: an incident vertex, an incident edge
// (its two vertex indices) crossed with a reference side, or a reference vertex. They do not
// depend on the pose, so the same touching features give the same id in the next step.
// Limits of the packing: face indices < 2^20, vertex indices < 2^16, faces of < 256 sides.
//
// Cost. O(F_A V_B + F_B V_A + E_A E_B) per pair with no heap allocation once the per-thread
// scratch buffers have grown to the largest shapes seen.
#pragma once

#include <optional>

#include "crush/collision/contact.h"

namespace crush::collision {

// Contact between two posed convex polyhedra: the common plane and up to 4 points on it, or
// nullopt when their gap exceeds the alert distance (alert_fraction * min(bounding radii)).
// `previous_normal` (may be null): last step's normal of this pair, tried first (warm seed).
std::optional<ContactManifold> collide_polyhedra(const PosedPolyhedron& a, const PosedPolyhedron& b,
                                                 const NarrowPhaseSettings& settings,
                                                 const Vec3* previous_normal = nullptr);

// Which part of a feature id says what (see the packing above); for tests and diagnostics.
enum class ReferenceKind : int { kFaceOfA = 1, kFaceOfB = 2, kEdgePair = 3 };
inline ReferenceKind reference_kind(std::uint64_t feature_id) {
  return static_cast<ReferenceKind>(feature_id >> 62);
}

}  // namespace crush::collision
