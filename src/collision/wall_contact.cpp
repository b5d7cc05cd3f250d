#include "crush/collision/wall_contact.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace crush::collision {
namespace {

constexpr int kMaxCandidates = 64;

}  // namespace

int reduce_to_four(ContactPoint* points, int count, const Vec3& normal) {
  if (count <= 4)
    return count;
  std::array<int, 4> keep{};
  keep[0] = 0;
  for (int i = 1; i < count; ++i) {
    if (points[i].gap < points[keep[0]].gap)
      keep[0] = i;
  }
  auto best = [&](auto&& score) {
    int chosen = -1;
    double best_score = -1.0;
    for (int i = 0; i < count; ++i) {
      const double s = score(points[i].point);
      if (s > best_score) {
        best_score = s;
        chosen = i;
      }
    }
    return chosen;
  };
  const Vec3 p0 = points[keep[0]].point;
  keep[1] = best([&](const Vec3& p) { return (p - p0).squaredNorm(); });
  const Vec3 p1 = points[keep[1]].point;
  keep[2] = best([&](const Vec3& p) { return std::abs((p1 - p0).cross(p - p0).dot(normal)); });
  const Vec3 p2 = points[keep[2]].point;
  // The fourth point adds the triangle outside the edge it sees most of.
  keep[3] = best([&](const Vec3& p) {
    const double a = (p1 - p0).cross(p - p0).dot(normal);
    const double b = (p2 - p1).cross(p - p1).dot(normal);
    const double c = (p0 - p2).cross(p - p2).dot(normal);
    const double orientation = (p1 - p0).cross(p2 - p0).dot(normal) >= 0.0 ? 1.0 : -1.0;
    return std::max({-orientation * a, -orientation * b, -orientation * c});
  });
  std::array<ContactPoint, 4> kept;
  for (int k = 0; k < 4; ++k)
    kept[k] = points[keep[k]];
  std::copy(kept.begin(), kept.end(), points);
  return 4;
}

std::optional<ContactManifold> collide_with_plane(const geometry::Plane& wall,
                                                  const PosedPolyhedron& body,
                                                  double alert_distance) {
  // Quick reject on the bounding sphere.
  if (wall.signed_distance(body.center) - body.bounding_radius > alert_distance) {
    return std::nullopt;
  }
  std::array<ContactPoint, kMaxCandidates> candidates;
  int count = 0;
  for (std::size_t i = 0; i < body.vertices.size(); ++i) {
    const double gap = wall.signed_distance(body.vertices[i]);
    if (gap >= alert_distance)
      continue;
    if (count == kMaxCandidates) {  // keep the deepest candidates
      auto shallowest =
          std::max_element(candidates.begin(), candidates.end(),
                           [](const auto& x, const auto& y) { return x.gap < y.gap; });
      if (shallowest->gap <= gap)
        continue;
      *shallowest = {body.vertices[i] - 0.5 * gap * wall.normal, gap, i};
      continue;
    }
    candidates[count++] = {body.vertices[i] - 0.5 * gap * wall.normal, gap, i};
  }
  if (count == 0)
    return std::nullopt;
  ContactManifold manifold;
  manifold.normal = wall.normal;
  manifold.point_count = reduce_to_four(candidates.data(), count, wall.normal);
  std::copy_n(candidates.begin(), manifold.point_count, manifold.points.begin());
  return manifold;
}

int collide_with_cylinder(const CylinderWall& wall, const PosedPolyhedron& body,
                          double alert_distance, std::vector<ContactManifold>& out) {
  const double center_radius =
      std::hypot(body.center.x() - wall.axis_x, body.center.y() - wall.axis_y);
  if (wall.radius - (center_radius + body.bounding_radius) > alert_distance)
    return 0;
  struct Candidate {
    double gap;
    std::size_t vertex;
    Vec3 inward;
  };
  std::array<Candidate, kMaxCandidates> candidates;
  int count = 0;
  for (std::size_t i = 0; i < body.vertices.size() && count < kMaxCandidates; ++i) {
    const Vec3& v = body.vertices[i];
    const double dx = v.x() - wall.axis_x;
    const double dy = v.y() - wall.axis_y;
    const double r = std::hypot(dx, dy);
    const double gap = wall.radius - r;
    if (gap >= alert_distance || r == 0.0)
      continue;
    candidates[count++] = {gap, i, Vec3(-dx / r, -dy / r, 0.0)};
  }
  std::sort(candidates.begin(), candidates.begin() + count,
            [](const Candidate& x, const Candidate& y) { return x.gap < y.gap; });
  const int kept = std::min(count, 4);
  for (int k = 0; k < kept; ++k) {
    const Candidate& c = candidates[k];
    ContactManifold manifold;
    manifold.normal = c.inward;
    manifold.points[0] = {body.vertices[c.vertex] - 0.5 * c.gap * c.inward, c.gap, c.vertex};
    manifold.point_count = 1;
    out.push_back(manifold);
  }
  return kept;
}

}  // namespace crush::collision
