#include "crush/geometry/plane_split.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace crush::geometry {
namespace {

double cross_2d(const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

// The plane section as a convex polygon, counter-clockwise about the plane normal (Andrew's
// monotone chain in a basis of the plane; drops duplicates and collinear points).
std::vector<Vec3> ordered_section(const std::vector<Vec3>& points, const Plane& plane,
                                  double merge_distance) {
  const Vec3 u = plane.normal.unitOrthogonal();
  const Vec3 w = plane.normal.cross(u);
  struct Projected {
    Eigen::Vector2d uv;
    Vec3 point;
  };
  std::vector<Projected> projected;
  projected.reserve(points.size());
  for (const Vec3& p : points)
    projected.push_back({{u.dot(p), w.dot(p)}, p});
  std::sort(projected.begin(), projected.end(), [](const Projected& a, const Projected& b) {
    return a.uv.x() != b.uv.x() ? a.uv.x() < b.uv.x() : a.uv.y() < b.uv.y();
  });
  std::vector<Projected> distinct;
  for (const Projected& p : projected) {
    const bool duplicate = std::any_of(distinct.begin(), distinct.end(), [&](const Projected& q) {
      return (q.uv - p.uv).norm() <= merge_distance;
    });
    if (!duplicate)
      distinct.push_back(p);
  }
  if (distinct.size() < 3)
    return {};
  std::vector<Projected> chain(2 * distinct.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < distinct.size(); ++i) {  // lower hull
    while (k >= 2 && cross_2d(chain[k - 2].uv, chain[k - 1].uv, distinct[i].uv) <= 0.0)
      --k;
    chain[k++] = distinct[i];
  }
  for (std::size_t i = distinct.size() - 1, lower = k + 1; i-- > 0;) {  // upper hull
    while (k >= lower && cross_2d(chain[k - 2].uv, chain[k - 1].uv, distinct[i].uv) <= 0.0)
      --k;
    chain[k++] = distinct[i];
  }
  std::vector<Vec3> polygon;
  for (std::size_t i = 0; i + 1 < k; ++i)
    polygon.push_back(chain[i].point);
  return polygon;
}

}  // namespace

double polygon_area(std::span<const Vec3> polygon) {
  if (polygon.size() < 3)
    return 0.0;
  Vec3 vector_area = Vec3::Zero();
  const Vec3 reference = polygon.front();
  for (std::size_t i = 1; i + 1 < polygon.size(); ++i) {
    vector_area += (polygon[i] - reference).cross(polygon[i + 1] - reference);
  }
  return 0.5 * vector_area.norm();
}

Result<SplitResult> split(const ConvexPolyhedron& polyhedron, const Plane& plane,
                          const SplitTolerance& tolerance) {
  if (!plane.normal.allFinite() || std::abs(plane.normal.norm() - 1.0) > 1e-9 ||
      !std::isfinite(plane.offset)) {
    return Error::invalid_argument("split plane normal must be a finite unit vector");
  }
  const auto& vertices = polyhedron.vertices();
  const double band = tolerance.band * polyhedron.length_scale();
  std::vector<double> distance(vertices.size());
  double lowest = INFINITY;
  double highest = -INFINITY;
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    distance[i] = plane.signed_distance(vertices[i]);
    lowest = std::min(lowest, distance[i]);
    highest = std::max(highest, distance[i]);
  }
  if (lowest >= -band || highest <= band) {
    return Error::degenerate("the plane misses or only touches the polyhedron");
  }

  std::vector<Vec3> behind_points;
  std::vector<Vec3> front_points;
  std::vector<Vec3> section_points;
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    if (std::abs(distance[i]) <= band) {
      const Vec3 on_plane = vertices[i] - distance[i] * plane.normal;
      section_points.push_back(on_plane);
    } else if (distance[i] < 0.0) {
      behind_points.push_back(vertices[i]);
    } else {
      front_points.push_back(vertices[i]);
    }
  }
  for (const Edge& edge : polyhedron.edges()) {
    const double da = distance[edge.from];
    const double db = distance[edge.to];
    if ((da < -band && db > band) || (da > band && db < -band)) {
      const double t = da / (da - db);
      section_points.push_back(vertices[edge.from] + t * (vertices[edge.to] - vertices[edge.from]));
    }
  }
  behind_points.insert(behind_points.end(), section_points.begin(), section_points.end());
  front_points.insert(front_points.end(), section_points.begin(), section_points.end());

  std::vector<Vec3> cut_polygon =
      ordered_section(section_points, plane, tolerance.hull.merge * polyhedron.length_scale());
  if (cut_polygon.size() < 3)
    return Error::degenerate("the cut polygon has fewer than 3 corners");

  auto child = [&](const std::vector<Vec3>& points, const char* side) -> Result<ConvexPolyhedron> {
    Result<ConvexPolyhedron> hull = ConvexPolyhedron::hull(points, tolerance.hull);
    if (!hull) {
      return Error::degenerate(std::string("child ") + side +
                               " the plane: " + hull.error().message);
    }
    const double fraction = hull->volume() / polyhedron.volume();
    if (fraction < tolerance.min_volume_fraction) {
      return Error::degenerate(std::string("child ") + side + " the plane has volume fraction " +
                               std::to_string(fraction) + ", below the minimum " +
                               std::to_string(tolerance.min_volume_fraction));
    }
    return hull;
  };
  Result<ConvexPolyhedron> behind = child(behind_points, "behind");
  if (!behind)
    return behind.error();
  Result<ConvexPolyhedron> front = child(front_points, "in front of");
  if (!front)
    return front.error();
  const double area = polygon_area(cut_polygon);
  return SplitResult{std::move(behind).value(), std::move(front).value(), std::move(cut_polygon),
                     area};
}

}  // namespace crush::geometry
