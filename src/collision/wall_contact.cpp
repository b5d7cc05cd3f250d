#include "crush/collision/wall_contact.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "point_reduction.h"

namespace crush::collision {
namespace {

constexpr int kMaxCandidates = 64;

}  // namespace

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
  const detail::KeptPoints kept = detail::reduce_to_four(
      static_cast<std::size_t>(count),
      [&](std::size_t i) -> const Vec3& { return candidates[i].point; },
      [&](std::size_t i) { return candidates[i].gap; },
      [&](std::size_t i) { return candidates[i].feature_id; }, wall.normal,
      detail::kDepthTie * body.bounding_radius);
  ContactManifold manifold;
  manifold.normal = wall.normal;
  manifold.point_count = static_cast<int>(kept.count);
  for (std::size_t k = 0; k < kept.count; ++k)
    manifold.points[k] = candidates[kept.index[k]];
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
