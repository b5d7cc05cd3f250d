#include "crush/geometry/convex_polyhedron.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <string>
#include <utility>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/convex_hull_3.h>

namespace crush::geometry {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Mesh = CGAL::Surface_mesh<Kernel::Point_3>;

double bounding_box_diagonal(std::span<const Vec3> points) {
  Vec3 lo = points.front();
  Vec3 hi = points.front();
  for (const Vec3& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  return (hi - lo).norm();
}

// Drops points closer than `distance` to an earlier kept point (sweep along x).
std::vector<Vec3> merge_near_duplicates(std::span<const Vec3> points, double distance) {
  std::vector<Vec3> sorted(points.begin(), points.end());
  std::sort(sorted.begin(), sorted.end(), [](const Vec3& p, const Vec3& q) {
    if (p.x() != q.x())
      return p.x() < q.x();
    if (p.y() != q.y())
      return p.y() < q.y();
    return p.z() < q.z();
  });
  std::vector<Vec3> kept;
  kept.reserve(sorted.size());
  const double distance_squared = distance * distance;
  for (const Vec3& p : sorted) {
    bool duplicate = false;
    for (auto it = kept.rbegin(); it != kept.rend() && it->x() >= p.x() - distance; ++it) {
      if ((*it - p).squaredNorm() <= distance_squared) {
        duplicate = true;
        break;
      }
    }
    if (!duplicate)
      kept.push_back(p);
  }
  return kept;
}

// Rejects sets that do not span a solid: coincident, collinear or coplanar points.
Status check_spans_solid(std::span<const Vec3> points, double length_scale,
                         double thickness_tolerance) {
  const double tolerance = thickness_tolerance * length_scale;
  const Vec3& origin = points.front();
  auto farthest = [&](auto&& distance) {
    std::size_t best = 0;
    double best_distance = -1.0;
    for (std::size_t i = 0; i < points.size(); ++i) {
      const double d = distance(points[i]);
      if (d > best_distance) {
        best_distance = d;
        best = i;
      }
    }
    return std::pair{best, best_distance};
  };
  const auto [i1, d1] = farthest([&](const Vec3& p) { return (p - origin).norm(); });
  if (d1 <= tolerance)
    return Error::degenerate("all points coincide");
  const Vec3 axis = (points[i1] - origin) / d1;
  const auto [i2, d2] = farthest([&](const Vec3& p) { return (p - origin).cross(axis).norm(); });
  if (d2 <= tolerance)
    return Error::degenerate("points are collinear");
  const Vec3 normal = axis.cross(points[i2] - origin).normalized();
  const auto [i3, d3] = farthest([&](const Vec3& p) { return std::abs((p - origin).dot(normal)); });
  if (d3 <= tolerance) {
    return Error::degenerate("points are coplanar (thickness " + std::to_string(d3 / length_scale) +
                             " of the length scale)");
  }
  return Status::Ok();
}

int find_root(std::vector<int>& parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

// Newell's method: robust normal of a planar polygon, magnitude twice its area.
Vec3 newell_normal(const std::vector<Vec3>& vertices, const std::vector<int>& face) {
  Vec3 normal = Vec3::Zero();
  const Vec3 reference = vertices[face.front()];
  for (std::size_t i = 0; i < face.size(); ++i) {
    const Vec3 p = vertices[face[i]] - reference;
    const Vec3 q = vertices[face[(i + 1) % face.size()]] - reference;
    normal += p.cross(q);
  }
  return normal;
}

}  // namespace

Plane Plane::through(const Vec3& point, const Vec3& normal) {
  const Vec3 unit = normal.normalized();
  return {unit, unit.dot(point)};
}

Result<ConvexPolyhedron> ConvexPolyhedron::hull(std::span<const Vec3> points,
                                                const HullTolerance& tolerance) {
  if (points.size() < 4) {
    return Error::degenerate("a polyhedron needs at least 4 points, got " +
                             std::to_string(points.size()));
  }
  for (const Vec3& p : points) {
    if (!p.allFinite())
      return Error::invalid_argument("point coordinates must be finite");
  }
  const double length_scale = bounding_box_diagonal(points);
  const std::vector<Vec3> distinct = merge_near_duplicates(points, tolerance.merge * length_scale);
  if (distinct.size() < 4) {
    return Error::degenerate("fewer than 4 distinct points after merging near-duplicates (" +
                             std::to_string(distinct.size()) + " left)");
  }
  if (Status spans = check_spans_solid(distinct, length_scale, tolerance.thickness); !spans) {
    return spans.error();
  }

  std::vector<Kernel::Point_3> cgal_points;
  cgal_points.reserve(distinct.size());
  for (const Vec3& p : distinct)
    cgal_points.emplace_back(p.x(), p.y(), p.z());
  Mesh mesh;
  CGAL::convex_hull_3(cgal_points.begin(), cgal_points.end(), mesh);
  if (mesh.number_of_faces() < 4)
    return Error::degenerate("hull has fewer than 4 faces");

  // Hull vertices and triangles, indexed densely.
  std::vector<Vec3> hull_vertices(mesh.number_of_vertices());
  for (Mesh::Vertex_index v : mesh.vertices()) {
    const auto& p = mesh.point(v);
    hull_vertices[v.idx()] = Vec3(p.x(), p.y(), p.z());
  }
  const std::size_t triangle_count = mesh.number_of_faces();
  std::vector<std::array<int, 3>> triangles(triangle_count);
  std::vector<Plane> triangle_planes(triangle_count);
  for (Mesh::Face_index f : mesh.faces()) {
    int corner = 0;
    for (Mesh::Halfedge_index h : CGAL::halfedges_around_face(mesh.halfedge(f), mesh)) {
      triangles[f.idx()][corner++] = static_cast<int>(mesh.target(h).idx());
    }
    const auto& t = triangles[f.idx()];
    const Vec3 normal = (hull_vertices[t[1]] - hull_vertices[t[0]])
                            .cross(hull_vertices[t[2]] - hull_vertices[t[0]]);
    triangle_planes[f.idx()] = Plane::through(hull_vertices[t[0]], normal);
  }

  // Merge adjacent triangles that lie in one plane (within the planarity tolerance).
  const double planarity = tolerance.planarity * length_scale;
  std::vector<int> group(triangle_count);
  std::iota(group.begin(), group.end(), 0);
  auto apex = [&](std::size_t triangle, int a, int b) {
    for (int v : triangles[triangle]) {
      if (v != a && v != b)
        return v;
    }
    return triangles[triangle][0];
  };
  for (Mesh::Halfedge_index h : mesh.halfedges()) {
    const Mesh::Face_index f = mesh.face(h);
    const Mesh::Face_index g = mesh.face(mesh.opposite(h));
    if (f.idx() >= g.idx())
      continue;
    const int a = static_cast<int>(mesh.source(h).idx());
    const int b = static_cast<int>(mesh.target(h).idx());
    const Plane& pf = triangle_planes[f.idx()];
    const Plane& pg = triangle_planes[g.idx()];
    const bool coplanar =
        pf.normal.dot(pg.normal) > 0.0 &&
        std::abs(pf.signed_distance(hull_vertices[apex(g.idx(), a, b)])) <= planarity &&
        std::abs(pg.signed_distance(hull_vertices[apex(f.idx(), a, b)])) <= planarity;
    if (coplanar)
      group[find_root(group, f.idx())] = find_root(group, g.idx());
  }

  // Boundary loop of every merged face: its halfedges whose opposite lies in another group.
  std::map<int, std::map<int, int>> next_in_loop;  // group -> (source -> target)
  for (Mesh::Halfedge_index h : mesh.halfedges()) {
    const int own = find_root(group, mesh.face(h).idx());
    const int other = find_root(group, mesh.face(mesh.opposite(h)).idx());
    if (own == other)
      continue;
    next_in_loop[own][static_cast<int>(mesh.source(h).idx())] =
        static_cast<int>(mesh.target(h).idx());
  }
  std::vector<std::vector<int>> loops;
  for (const auto& [owner, next] : next_in_loop) {
    std::vector<int> loop;
    int v = next.begin()->first;
    do {
      loop.push_back(v);
      const auto it = next.find(v);
      if (it == next.end() || loop.size() > next.size()) {
        return Error::degenerate("merged hull face is not a single boundary loop");
      }
      v = it->second;
    } while (v != loop.front());
    if (loop.size() != next.size()) {
      return Error::degenerate("merged hull face has more than one boundary loop");
    }
    loops.push_back(std::move(loop));
  }

  // Vertices in fewer than three faces lie on an edge or inside a face: drop them.
  std::vector<int> face_count(hull_vertices.size(), 0);
  for (const auto& loop : loops) {
    for (int v : loop)
      ++face_count[v];
  }
  std::vector<int> new_index(hull_vertices.size(), -1);
  ConvexPolyhedron result;
  for (std::size_t v = 0; v < hull_vertices.size(); ++v) {
    if (face_count[v] >= 3) {
      new_index[v] = static_cast<int>(result.vertices_.size());
      result.vertices_.push_back(hull_vertices[v]);
    }
  }
  for (const auto& loop : loops) {
    std::vector<int> face;
    for (int v : loop) {
      if (new_index[v] >= 0)
        face.push_back(new_index[v]);
    }
    if (face.size() < 3)
      return Error::degenerate("a merged face has fewer than 3 corners");
    result.faces_.push_back(std::move(face));
  }
  result.make_canonical();
  result.rebuild_derived();
  if (Status valid = result.validate(tolerance); !valid)
    return valid.error();
  return result;
}

// CGAL's hull may list vertices and faces in an order that depends on its internal state, so
// the same points could give bitwise-different sums (volume, inertia) in a long-running
// process. Sorting vertices lexicographically and faces by their smallest vertex makes the
// polyhedron a function of its point set alone.
void ConvexPolyhedron::make_canonical() {
  std::vector<int> order(vertices_.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int i, int j) {
    const Vec3& p = vertices_[i];
    const Vec3& q = vertices_[j];
    if (p.x() != q.x())
      return p.x() < q.x();
    if (p.y() != q.y())
      return p.y() < q.y();
    return p.z() < q.z();
  });
  std::vector<int> new_index(vertices_.size());
  std::vector<Vec3> sorted(vertices_.size());
  for (std::size_t k = 0; k < order.size(); ++k) {
    new_index[order[k]] = static_cast<int>(k);
    sorted[k] = vertices_[order[k]];
  }
  vertices_ = std::move(sorted);
  for (auto& face : faces_) {
    for (int& v : face)
      v = new_index[v];
    std::rotate(face.begin(), std::min_element(face.begin(), face.end()), face.end());
  }
  std::sort(faces_.begin(), faces_.end());
}

Result<ConvexPolyhedron> ConvexPolyhedron::from_faces(std::vector<Vec3> vertices,
                                                      std::vector<std::vector<int>> faces) {
  ConvexPolyhedron result;
  result.vertices_ = std::move(vertices);
  result.faces_ = std::move(faces);
  if (result.vertices_.size() < 4)
    return Error::degenerate("fewer than 4 vertices");
  for (const auto& face : result.faces_) {
    for (int v : face) {
      if (v < 0 || v >= static_cast<int>(result.vertices_.size())) {
        return Error::invalid_argument("face vertex index out of range");
      }
    }
  }
  result.rebuild_derived();
  if (Status valid = result.validate(); !valid)
    return valid.error();
  return result;
}

Result<ConvexPolyhedron> ConvexPolyhedron::box(double lx, double ly, double lz) {
  if (!(lx > 0.0 && ly > 0.0 && lz > 0.0) || !std::isfinite(lx * ly * lz)) {
    return Error::invalid_argument("box edge lengths must be finite and > 0");
  }
  std::vector<Vec3> corners;
  for (double sx : {-0.5, 0.5}) {
    for (double sy : {-0.5, 0.5}) {
      for (double sz : {-0.5, 0.5})
        corners.emplace_back(sx * lx, sy * ly, sz * lz);
    }
  }
  return hull(corners);
}

void ConvexPolyhedron::rebuild_derived() {
  length_scale_ = bounding_box_diagonal(vertices_);
  face_planes_.clear();
  for (const auto& face : faces_) {
    const Vec3 normal = newell_normal(vertices_, face).normalized();
    double offset = 0.0;
    for (int v : face)
      offset += normal.dot(vertices_[v]);
    face_planes_.push_back({normal, offset / static_cast<double>(face.size())});
  }
  edges_.clear();
  std::map<std::pair<int, int>, std::size_t> edge_of;
  for (std::size_t f = 0; f < faces_.size(); ++f) {
    const auto& face = faces_[f];
    for (std::size_t i = 0; i < face.size(); ++i) {
      const int a = face[i];
      const int b = face[(i + 1) % face.size()];
      const auto key = std::minmax(a, b);
      const auto [it, inserted] = edge_of.try_emplace(key, edges_.size());
      if (inserted) {
        edges_.push_back({a, b, static_cast<int>(f), -1});
      } else {
        edges_[it->second].right_face = static_cast<int>(f);
      }
    }
  }
}

double ConvexPolyhedron::volume() const {
  const Vec3 reference = vertices_.front();
  double six_volume = 0.0;
  for (const auto& face : faces_) {
    const Vec3 p0 = vertices_[face[0]] - reference;
    for (std::size_t i = 1; i + 1 < face.size(); ++i) {
      six_volume +=
          p0.dot((vertices_[face[i]] - reference).cross(vertices_[face[i + 1]] - reference));
    }
  }
  return six_volume / 6.0;
}

int ConvexPolyhedron::euler_characteristic() const {
  return static_cast<int>(vertices_.size()) - static_cast<int>(edges_.size()) +
         static_cast<int>(faces_.size());
}

Status ConvexPolyhedron::validate(const HullTolerance& tolerance) const {
  const int vertex_count = static_cast<int>(vertices_.size());
  if (vertex_count < 4 || faces_.size() < 4) {
    return Error::degenerate("fewer than 4 vertices or faces");
  }
  // Closed 2-manifold: each directed edge once, and its reverse once.
  std::map<std::pair<int, int>, int> directed;
  std::vector<int> faces_at_vertex(vertex_count, 0);
  for (const auto& face : faces_) {
    if (face.size() < 3)
      return Error::degenerate("a face has fewer than 3 vertices");
    for (std::size_t i = 0; i < face.size(); ++i) {
      const int a = face[i];
      const int b = face[(i + 1) % face.size()];
      if (a < 0 || a >= vertex_count)
        return Error::internal("face vertex index out of range");
      if (a == b)
        return Error::degenerate("a face repeats a vertex");
      ++faces_at_vertex[a];
      if (++directed[{a, b}] > 1)
        return Error::degenerate("a directed edge is used twice");
    }
  }
  for (const auto& [edge, count] : directed) {
    if (!directed.contains({edge.second, edge.first})) {
      return Error::degenerate("not closed: edge " + std::to_string(edge.first) + "-" +
                               std::to_string(edge.second) + " has one face");
    }
  }
  for (int count : faces_at_vertex) {
    if (count < 3)
      return Error::degenerate("a vertex belongs to fewer than 3 faces");
  }
  if (euler_characteristic() != 2) {
    return Error::degenerate("V - E + F = " + std::to_string(euler_characteristic()) + ", not 2");
  }
  // Planar faces and convexity, within a tolerance relative to the size.
  const double band = 10.0 * (tolerance.planarity + tolerance.merge) * length_scale_;
  for (std::size_t f = 0; f < faces_.size(); ++f) {
    const Plane& plane = face_planes_[f];
    for (int v : faces_[f]) {
      if (std::abs(plane.signed_distance(vertices_[v])) > band) {
        return Error::degenerate("face " + std::to_string(f) + " is not planar");
      }
    }
    for (const Vec3& x : vertices_) {
      if (plane.signed_distance(x) > band) {
        return Error::degenerate("not convex: a vertex lies in front of face " + std::to_string(f));
      }
    }
  }
  const double min_distance = tolerance.merge * length_scale_;
  for (int i = 0; i < vertex_count; ++i) {
    for (int j = i + 1; j < vertex_count; ++j) {
      if ((vertices_[i] - vertices_[j]).norm() < min_distance) {
        return Error::degenerate("vertices " + std::to_string(i) + " and " + std::to_string(j) +
                                 " nearly coincide");
      }
    }
  }
  if (!(volume() > 0.0))
    return Error::degenerate("volume is not positive");
  return Status::Ok();
}

ConvexPolyhedron ConvexPolyhedron::transformed(const Eigen::Isometry3d& transform) const {
  ConvexPolyhedron moved = *this;
  for (Vec3& v : moved.vertices_)
    v = transform * v;
  moved.rebuild_derived();
  return moved;
}

int ConvexPolyhedron::support_vertex(const Vec3& direction) const {
  int best = 0;
  double best_value = direction.dot(vertices_[0]);
  for (int i = 1; i < static_cast<int>(vertices_.size()); ++i) {
    const double value = direction.dot(vertices_[i]);
    if (value > best_value) {
      best_value = value;
      best = i;
    }
  }
  return best;
}

}  // namespace crush::geometry
