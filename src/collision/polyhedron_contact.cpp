#include "crush/collision/polyhedron_contact.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <vector>

#include "point_reduction.h"

namespace crush::collision {
namespace {

using geometry::ConvexPolyhedron;
using geometry::Plane;

// Preference margins, relative to the smaller bounding radius. An axis must beat the preferred
// one by more than this to replace it (faces of A over faces of B over edge pairs; last step's
// normal over all), which keeps resting contacts on the same reference face.
// The same margin decides which of two nearly equally deep points a patch keeps.
constexpr double kAxisPreference = detail::kDepthTie;
// Edge pairs with |u x v| < kParallelSine |u| |v| have no defined cross-product axis (the face
// axes cover them).
constexpr double kParallelSine = 1e-6;
// A candidate axis counts as last step's normal when their cosine exceeds this (about 1.8 deg).
constexpr double kWarmCosine = 0.9995;

constexpr double kInfinity = std::numeric_limits<double>::infinity();

enum class AxisKind { kFaceOfA, kFaceOfB, kEdgePair };

struct Axis {
  AxisKind kind = AxisKind::kFaceOfA;
  int index_a = -1;             // face of A, or edge of A
  int index_b = -1;             // face of B, or edge of B
  Vec3 normal = Vec3::UnitZ();  // unit, from A to B
  double separation = -kInfinity;
  double score = -kInfinity;  // separation plus the preference bonuses
};

// One edge in world space with the data of the Gauss-map test: the normals of its two faces
// (negated for B, since the Minkowski difference A - B has B's Gauss map reflected) and their
// cross product, the normal of the great circle through them.
struct EdgeFrame {
  Vec3 start;
  Vec3 direction;
  Vec3 normal_left;
  Vec3 normal_right;
  Vec3 right_cross_left;
  int index;  // in shape->edges()
};

struct ClipVertex {
  Vec3 point;
  std::uint64_t id;  // point part of the feature id
  int out_tag;       // line the polygon edge leaving this vertex lies on (see clip_polygon)
};

struct Scratch {
  std::vector<EdgeFrame> edges_a;
  std::vector<EdgeFrame> edges_b;
  std::vector<ClipVertex> polygon;
  std::vector<ClipVertex> clipped;
  std::vector<double> gaps;
};

Scratch& scratch() {
  thread_local Scratch buffers;
  return buffers;
}

// Feature id packing: [63:62] reference kind, [61:42] reference face (or edge of A),
// [41:0] point part: [41:40] point type, [39:0] payload.
constexpr int kPointTypeShift = 40;
constexpr std::uint64_t kIncidentVertex = 0;
constexpr std::uint64_t kIncidentEdgeBySide = 1;
constexpr std::uint64_t kSideBySide = 2;

std::uint64_t feature_id(ReferenceKind kind, int reference_index, std::uint64_t point_part) {
  assert(reference_index >= 0 && reference_index < (1 << 20));
  return (std::uint64_t(kind) << 62) | (std::uint64_t(reference_index) << 42) | point_part;
}

std::uint64_t incident_vertex_id(int vertex) {
  assert(vertex >= 0 && vertex < (1 << 16));
  return (kIncidentVertex << kPointTypeShift) | std::uint64_t(vertex);
}

std::uint64_t incident_edge_by_side_id(int from, int to, int side) {
  assert(from >= 0 && from < (1 << 16) && to >= 0 && to < (1 << 16) && side < 256);
  const auto lo = std::uint64_t(std::min(from, to));
  const auto hi = std::uint64_t(std::max(from, to));
  return (kIncidentEdgeBySide << kPointTypeShift) | (lo << 24) | (hi << 8) | std::uint64_t(side);
}

std::uint64_t side_by_side_id(int side_1, int side_2) {
  assert(side_1 < 256 && side_2 < 256);
  const auto lo = std::uint64_t(std::min(side_1, side_2));
  const auto hi = std::uint64_t(std::max(side_1, side_2));
  return (kSideBySide << kPointTypeShift) | (lo << 8) | hi;
}

double min_projection(const std::vector<Vec3>& vertices, const Vec3& direction) {
  double lowest = kInfinity;
  for (const Vec3& v : vertices)
    lowest = std::min(lowest, direction.dot(v));
  return lowest;
}

double max_projection(const std::vector<Vec3>& vertices, const Vec3& direction) {
  double highest = -kInfinity;
  for (const Vec3& v : vertices)
    highest = std::max(highest, direction.dot(v));
  return highest;
}

int support_vertex(const std::vector<Vec3>& vertices, const Vec3& direction) {
  int best = 0;
  double highest = -kInfinity;
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    const double projection = direction.dot(vertices[i]);
    if (projection > highest) {
      highest = projection;
      best = static_cast<int>(i);
    }
  }
  return best;
}

// Whether x . g exceeds `threshold` somewhere on the arc of unit vectors from u to v (shorter
// than a half circle). The largest value is the norm of g's projection on the plane of u and v
// if that projection points into the arc, else the larger end. With gu = g.u, gv = g.v, c = u.v
// the projection is alpha u + beta v with alpha ~ gu - c gv, beta ~ gv - c gu, and its squared
// norm is (gu^2 - 2 c gu gv + gv^2) / (1 - c^2).
bool arc_exceeds(const Vec3& u, const Vec3& v, const Vec3& g, double threshold) {
  const double gu = g.dot(u);
  const double gv = g.dot(v);
  const double c = u.dot(v);
  // Evaluated without branches: the outcome is data-dependent and mispredicts often.
  const bool at_ends = (gu > threshold) | (gv > threshold);
  const bool projection_on_arc = (gu - c * gv >= 0.0) & (gv - c * gu >= 0.0);
  const bool projection_exceeds = (threshold < 0.0) | (gu * gu - 2.0 * c * gu * gv + gv * gv >
                                                       threshold * threshold * (1.0 - c * c));
  return at_ends | (projection_on_arc & projection_exceeds);
}

// Frames of the edges that can carry a winning edge axis. An edge axis x lies in the Gauss-map
// arc of its edge of A (where max_A x.v = x.p_a for p_a on the edge) and in the negated arc of
// its edge of B (where min_B x.v = x.p_b); with witnesses w_B in B and w_A in A its separation
// is at most x.(w_B - p_a) and at most x.(p_b - w_A). Edges whose arc keeps that bound at or
// below `threshold` (the best score so far) cannot win and are dropped.
void fill_edge_frames(const PosedPolyhedron& body, bool of_b, const Vec3& witness, double threshold,
                      std::vector<EdgeFrame>& frames) {
  const auto& edges = body.shape->edges();
  frames.clear();
  const double sign = of_b ? -1.0 : 1.0;
  for (std::size_t e = 0; e < edges.size(); ++e) {
    const geometry::Edge& edge = edges[e];
    const Vec3& start = body.vertices[edge.from];
    const Vec3 normal_left = sign * body.face_planes[edge.left_face].normal;
    const Vec3 normal_right = sign * body.face_planes[edge.right_face].normal;
    const Vec3 reach = of_b ? Vec3(start - witness) : Vec3(witness - start);
    if (!arc_exceeds(normal_left, normal_right, reach, threshold))
      continue;
    frames.push_back({start, body.vertices[edge.to] - start, normal_left, normal_right,
                      normal_right.cross(normal_left), static_cast<int>(e)});
  }
}

// Gregorius (GDC 2013): the arcs (a, b) and (c, d) of two edges' Gauss maps cross, i.e. the
// edges build a face of the Minkowski difference. b_x_a = b x a, d_x_c = d x c.
bool is_minkowski_face(const EdgeFrame& edge_a, const EdgeFrame& edge_b) {
  const double cba = edge_b.normal_left.dot(edge_a.right_cross_left);
  const double dba = edge_b.normal_right.dot(edge_a.right_cross_left);
  const double adc = edge_a.normal_left.dot(edge_b.right_cross_left);
  const double bdc = edge_a.normal_right.dot(edge_b.right_cross_left);
  return cba * dba < 0.0 && adc * bdc < 0.0 && cba * bdc > 0.0;
}

class AxisSearch {
 public:
  AxisSearch(double preference, const Vec3* previous_normal)
      : preference_(preference), previous_normal_(previous_normal) {}

  void offer(AxisKind kind, int index_a, int index_b, const Vec3& normal, double separation) {
    double score = separation;
    if (kind == AxisKind::kFaceOfB)
      score -= 0.5 * preference_;
    else if (kind == AxisKind::kEdgePair)
      score -= preference_;
    if (previous_normal_ != nullptr && normal.dot(*previous_normal_) > kWarmCosine)
      score += preference_;
    if (score > best_.score)
      best_ = {kind, index_a, index_b, normal, separation, score};
  }
  const Axis& best() const { return best_; }

 private:
  double preference_;
  const Vec3* previous_normal_;
  Axis best_;
};

// Sutherland-Hodgman: keeps the part of `input` with side_normal . x <= side_offset. Each output
// vertex records which lines it lies on, so its id does not depend on the pose: a polygon edge's
// out_tag is the incident edge it lies on (>= 0, local index in the incident face) or a reference
// side it was cut along (-1 - side).
void clip_polygon(const std::vector<ClipVertex>& input, const Vec3& side_normal, double side_offset,
                  int side, std::span<const int> incident_face, std::vector<ClipVertex>& output) {
  output.clear();
  const std::size_t count = input.size();
  if (count == 0)
    return;
  auto crossing_id = [&](int tag) {
    if (tag >= 0) {
      const std::size_t next = (std::size_t(tag) + 1) % incident_face.size();
      return incident_edge_by_side_id(incident_face[std::size_t(tag)], incident_face[next], side);
    }
    return side_by_side_id(-1 - tag, side);
  };
  const ClipVertex* start = &input[count - 1];
  double start_distance = side_normal.dot(start->point) - side_offset;
  for (std::size_t i = 0; i < count; ++i) {
    const ClipVertex& end = input[i];
    const double end_distance = side_normal.dot(end.point) - side_offset;
    const bool start_inside = start_distance <= 0.0;
    const bool end_inside = end_distance <= 0.0;
    if (start_inside != end_inside) {
      const double t = start_distance / (start_distance - end_distance);
      const Vec3 crossing = start->point + t * (end.point - start->point);
      const int tag = start->out_tag;
      output.push_back({crossing, crossing_id(tag), end_inside ? tag : -1 - side});
    }
    if (end_inside)
      output.push_back(end);
    start = &end;
    start_distance = end_distance;
  }
}

// Keeps at most four of the clipped polygon's points (point_reduction.h).
void reduce_to_four(std::vector<ClipVertex>& points, std::vector<double>& gaps, const Vec3& normal,
                    double depth_tie) {
  const detail::KeptPoints kept = detail::reduce_to_four(
      points.size(), [&](std::size_t i) -> const Vec3& { return points[i].point; },
      [&](std::size_t i) { return gaps[i]; }, [&](std::size_t i) { return points[i].id; }, normal,
      depth_tie);
  std::array<ClipVertex, 4> kept_points{};
  std::array<double, 4> kept_gaps{};
  for (std::size_t k = 0; k < kept.count; ++k) {
    kept_points[k] = points[kept.index[k]];
    kept_gaps[k] = gaps[kept.index[k]];
  }
  points.assign(kept_points.begin(), kept_points.begin() + std::ptrdiff_t(kept.count));
  gaps.assign(kept_gaps.begin(), kept_gaps.begin() + std::ptrdiff_t(kept.count));
}

// Face contact: clip the incident face against the reference face's side planes.
void face_contact(const PosedPolyhedron& reference, int reference_face,
                  const PosedPolyhedron& incident, ReferenceKind kind, double alert,
                  double depth_tie, ContactManifold& manifold) {
  const Plane& plane = reference.face_planes[reference_face];
  const Vec3& normal = plane.normal;
  // Incident face: among the faces around the support vertex along -normal, the most
  // anti-parallel one.
  const int support = support_vertex(incident.vertices, -normal);
  const auto& incident_faces = incident.shape->faces();
  int incident_face = -1;
  double lowest_cosine = kInfinity;
  for (std::size_t f = 0; f < incident_faces.size(); ++f) {
    const auto& face = incident_faces[f];
    if (std::find(face.begin(), face.end(), support) == face.end())
      continue;
    const double cosine = incident.face_planes[f].normal.dot(normal);
    if (cosine < lowest_cosine) {
      lowest_cosine = cosine;
      incident_face = static_cast<int>(f);
    }
  }
  assert(incident_face >= 0);
  const std::vector<int>& incident_polygon = incident_faces[std::size_t(incident_face)];

  Scratch& buffers = scratch();
  std::vector<ClipVertex>& polygon = buffers.polygon;
  std::vector<ClipVertex>& clipped = buffers.clipped;
  polygon.clear();
  for (std::size_t i = 0; i < incident_polygon.size(); ++i) {
    const int v = incident_polygon[i];
    polygon.push_back({incident.vertices[v], incident_vertex_id(v), static_cast<int>(i)});
  }
  const std::vector<int>& reference_polygon = reference.shape->faces()[std::size_t(reference_face)];
  const std::size_t sides = reference_polygon.size();
  for (std::size_t k = 0; k < sides && !polygon.empty(); ++k) {
    const Vec3& from = reference.vertices[reference_polygon[k]];
    const Vec3& to = reference.vertices[reference_polygon[(k + 1) % sides]];
    const Vec3 side_normal = (to - from).cross(normal);
    clip_polygon(polygon, side_normal, side_normal.dot(from), static_cast<int>(k), incident_polygon,
                 clipped);
    std::swap(polygon, clipped);
  }

  // Keep the points within the alert band.
  std::size_t kept = 0;
  std::vector<double>& gaps = buffers.gaps;
  gaps.clear();
  for (const ClipVertex& vertex : polygon) {
    const double height = plane.signed_distance(vertex.point);
    if (height <= alert) {
      polygon[kept++] = vertex;
      gaps.push_back(height);
    }
  }
  polygon.resize(kept);
  if (kept == 0) {
    // The incident face misses the reference face's prism (the axis won by the face preference,
    // or the closest features are a vertex and an edge): keep the support vertex alone, with the
    // axis separation as its gap (a lower bound of the distance).
    polygon.push_back({incident.vertices[support], incident_vertex_id(support), 0});
    gaps.push_back(plane.signed_distance(incident.vertices[support]));
  }
  reduce_to_four(polygon, gaps, normal, depth_tie);

  manifold.normal = kind == ReferenceKind::kFaceOfA ? normal : Vec3(-normal);
  manifold.point_count = static_cast<int>(polygon.size());
  for (std::size_t i = 0; i < polygon.size(); ++i) {
    ContactPoint& point = manifold.points[i];
    point.point = polygon[i].point - 0.5 * gaps[i] * normal;
    point.gap = gaps[i];
    point.feature_id = feature_id(kind, reference_face, polygon[i].id);
  }
}

// Closest points of segments p1 + s d1 and p2 + t d2, s, t in [0, 1] (Ericson 5.1.9).
void closest_points_of_segments(const Vec3& p1, const Vec3& d1, const Vec3& p2, const Vec3& d2,
                                Vec3& c1, Vec3& c2) {
  const Vec3 r = p1 - p2;
  const double a = d1.squaredNorm();
  const double e = d2.squaredNorm();
  const double f = d2.dot(r);
  const double c = d1.dot(r);
  const double b = d1.dot(d2);
  const double denominator = a * e - b * b;
  double s = denominator > 0.0 ? std::clamp((b * f - c * e) / denominator, 0.0, 1.0) : 0.0;
  double t = (b * s + f) / e;
  if (t < 0.0) {
    t = 0.0;
    s = std::clamp(-c / a, 0.0, 1.0);
  } else if (t > 1.0) {
    t = 1.0;
    s = std::clamp((b - c) / a, 0.0, 1.0);
  }
  c1 = p1 + s * d1;
  c2 = p2 + t * d2;
}

void edge_contact(const Axis& axis, const PosedPolyhedron& a, const PosedPolyhedron& b,
                  ContactManifold& manifold) {
  const geometry::Edge& edge_a = a.shape->edges()[std::size_t(axis.index_a)];
  const geometry::Edge& edge_b = b.shape->edges()[std::size_t(axis.index_b)];
  const Vec3& start_a = a.vertices[edge_a.from];
  const Vec3& start_b = b.vertices[edge_b.from];
  Vec3 on_a;
  Vec3 on_b;
  closest_points_of_segments(start_a, a.vertices[edge_a.to] - start_a, start_b,
                             b.vertices[edge_b.to] - start_b, on_a, on_b);
  manifold.normal = axis.normal;
  manifold.point_count = 1;
  ContactPoint& point = manifold.points[0];
  point.point = 0.5 * (on_a + on_b);
  point.gap = axis.separation;
  point.feature_id =
      feature_id(ReferenceKind::kEdgePair, axis.index_a, std::uint64_t(axis.index_b));
}

}  // namespace

std::optional<ContactManifold> collide_polyhedra(const PosedPolyhedron& a, const PosedPolyhedron& b,
                                                 const NarrowPhaseSettings& settings,
                                                 const Vec3* previous_normal) {
  assert(a.shape != nullptr && b.shape != nullptr);
  const double scale = std::min(a.bounding_radius, b.bounding_radius);
  const double alert = settings.alert_fraction * scale;
  const double preference = kAxisPreference * scale;

  // Bounding spheres, then last step's normal: the cheap ways to find a separating axis.
  const double center_distance = (b.center - a.center).norm();
  if (center_distance - a.bounding_radius - b.bounding_radius > alert)
    return std::nullopt;
  Vec3 warm_normal;
  if (previous_normal != nullptr) {
    warm_normal = previous_normal->normalized();
    const double separation =
        min_projection(b.vertices, warm_normal) - max_projection(a.vertices, warm_normal);
    if (separation > alert)
      return std::nullopt;
  }
  AxisSearch search(preference, previous_normal != nullptr ? &warm_normal : nullptr);
  // A candidate's score exceeds its separation by at most the warm bonus.
  const double bonus = previous_normal != nullptr ? preference : 0.0;

  // Witnesses: the vertex of each body farthest towards the other. The separation along a face
  // normal n of A is min_B n.v - offset <= n.witness_b - offset, so faces whose bound cannot beat
  // the best score so far are skipped without the O(V) pass (and likewise for B).
  const Vec3 between = b.center - a.center;
  const Vec3& witness_a = a.vertices[std::size_t(support_vertex(a.vertices, between))];
  const Vec3& witness_b = b.vertices[std::size_t(support_vertex(b.vertices, -between))];
  const std::size_t faces_a = a.face_planes.size();
  const std::size_t faces_b = b.face_planes.size();
  auto bound_a = [&](std::size_t f) { return a.face_planes[f].signed_distance(witness_b); };
  auto bound_b = [&](std::size_t f) { return b.face_planes[f].signed_distance(witness_a); };
  // Returns false when the face separates the bodies by more than the alert distance.
  auto try_face_a = [&](std::size_t f) {
    const Plane& plane = a.face_planes[f];
    const double separation = min_projection(b.vertices, plane.normal) - plane.offset;
    search.offer(AxisKind::kFaceOfA, static_cast<int>(f), -1, plane.normal, separation);
    return separation <= alert;
  };
  auto try_face_b = [&](std::size_t f) {
    const Plane& plane = b.face_planes[f];
    const double separation = min_projection(a.vertices, plane.normal) - plane.offset;
    search.offer(AxisKind::kFaceOfB, -1, static_cast<int>(f), -plane.normal, separation);
    return separation <= alert;
  };
  // The most promising face of each body first, so that the bound prunes the others.
  std::size_t first_a = 0;
  for (std::size_t f = 1; f < faces_a; ++f) {
    if (bound_a(f) > bound_a(first_a))
      first_a = f;
  }
  std::size_t first_b = 0;
  for (std::size_t f = 1; f < faces_b; ++f) {
    if (bound_b(f) > bound_b(first_b))
      first_b = f;
  }
  if (!try_face_a(first_a) || !try_face_b(first_b))
    return std::nullopt;
  for (std::size_t f = 0; f < faces_a; ++f) {
    if (f != first_a && bound_a(f) + bonus > search.best().score && !try_face_a(f))
      return std::nullopt;
  }
  for (std::size_t f = 0; f < faces_b; ++f) {
    if (f != first_b && bound_b(f) + bonus > search.best().score && !try_face_b(f))
      return std::nullopt;
  }

  // Edge axes, only for edge pairs that build a face of the Minkowski difference; the edges are
  // then the supporting features along the axis.
  Scratch& buffers = scratch();
  const double best_face_score = search.best().score;
  fill_edge_frames(a, false, witness_b, best_face_score, buffers.edges_a);
  fill_edge_frames(b, true, witness_a, best_face_score, buffers.edges_b);
  const double parallel_sine_squared = kParallelSine * kParallelSine;
  for (std::size_t i = 0; i < buffers.edges_a.size(); ++i) {
    const EdgeFrame& edge_a = buffers.edges_a[i];
    const double length_a_squared = edge_a.direction.squaredNorm();
    for (std::size_t j = 0; j < buffers.edges_b.size(); ++j) {
      const EdgeFrame& edge_b = buffers.edges_b[j];
      if (!is_minkowski_face(edge_a, edge_b))
        continue;
      Vec3 axis = edge_a.direction.cross(edge_b.direction);
      const double axis_squared = axis.squaredNorm();
      if (axis_squared < parallel_sine_squared * length_a_squared * edge_b.direction.squaredNorm())
        continue;
      axis /= std::sqrt(axis_squared);
      // Outward from A: inside the arc of A's two face normals.
      if (axis.dot(edge_a.normal_left + edge_a.normal_right) < 0.0)
        axis = -axis;
      const double separation = axis.dot(edge_b.start - edge_a.start);
      if (separation > alert)
        return std::nullopt;
      search.offer(AxisKind::kEdgePair, edge_a.index, edge_b.index, axis, separation);
    }
  }

  ContactManifold manifold;
  const Axis& best = search.best();
  switch (best.kind) {
    case AxisKind::kFaceOfA:
      face_contact(a, best.index_a, b, ReferenceKind::kFaceOfA, alert, preference, manifold);
      break;
    case AxisKind::kFaceOfB:
      face_contact(b, best.index_b, a, ReferenceKind::kFaceOfB, alert, preference, manifold);
      break;
    case AxisKind::kEdgePair:
      edge_contact(best, a, b, manifold);
      break;
  }
  return manifold;
}

}  // namespace crush::collision
