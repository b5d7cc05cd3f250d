// The one reduction of a contact patch's candidate points to at most four, shared by the
// polyhedron-polyhedron face contact (polyhedron_contact.cpp) and the plate contact
// (wall_contact.cpp). Private to the collision module.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <utility>

#include "crush/collision/contact.h"

namespace crush::collision::detail {

// Two candidates whose depths differ by less than kDepthTie times the smaller body's bounding
// radius count as equally deep; areas and distances within kRelativeTie of the best count as
// equal. Ties go to the smaller feature id, so that round-off between steps does not flip which
// points of a symmetric patch (a face resting flat, a regular octagon of equally deep points)
// are kept, and their warm starts are found again.
constexpr double kDepthTie = 1e-3;
constexpr double kRelativeTie = 1e-3;

struct KeptPoints {
  std::array<std::size_t, 4> index{};  // into the candidates, in the order chosen
  std::size_t count = 0;
};

// The index in [0, count) maximising value(i); values within max(relative_tie |best|,
// absolute_tie) of the best count as equal and the smallest id(i) among them wins. Returns
// count when no value exceeds `floor`.
template <typename Value, typename Id>
std::size_t stable_argmax(std::size_t count, Value&& value, Id&& id, double relative_tie,
                          double absolute_tie, double floor) {
  double best_value = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < count; ++i)
    best_value = std::max(best_value, value(i));
  if (!(best_value > floor))
    return count;
  const double threshold = best_value - std::max(relative_tie * std::abs(best_value), absolute_tie);
  std::size_t best = count;
  for (std::size_t i = 0; i < count; ++i) {
    if (value(i) >= threshold && (best == count || id(i) < id(best)))
      best = i;
  }
  return best;
}

// At most four of `count` candidates that keep the patch's extent: the deepest (smallest
// gap(i), ties within `depth_tie`), the farthest from it, then greedily the point that adds the
// most area to the polygon kept so far (Jolt's PruneContactPoints). point(i) is a candidate's
// position, id(i) its feature id; `normal` is the patch's. With four or fewer candidates all
// are kept, in their order.
template <typename Point, typename Gap, typename Id>
KeptPoints reduce_to_four(std::size_t count, Point&& point, Gap&& gap, Id&& id, const Vec3& normal,
                          double depth_tie) {
  KeptPoints kept;
  if (count <= 4) {
    for (std::size_t i = 0; i < count; ++i)
      kept.index[kept.count++] = i;
    return kept;
  }
  auto& k = kept.index;
  k[0] = stable_argmax(
      count, [&](std::size_t i) { return -gap(i); }, id, 0.0, depth_tie,
      -std::numeric_limits<double>::infinity());
  kept.count = 1;
  k[1] = stable_argmax(
      count, [&](std::size_t i) { return (point(i) - point(k[0])).squaredNorm(); }, id,
      kRelativeTie, 0.0, 0.0);
  if (k[1] == count)
    return kept;  // every candidate at the deepest one's place
  kept.count = 2;
  auto twice_area = [&](std::size_t p, std::size_t q, std::size_t r) {
    return (point(q) - point(p)).cross(point(r) - point(p)).dot(normal);
  };
  // Third point: the largest area on either side of the first two (it sets the orientation).
  const std::size_t third = stable_argmax(
      count, [&](std::size_t i) { return std::abs(twice_area(k[0], k[1], i)); }, id, kRelativeTie,
      0.0, 0.0);
  if (third == count)
    return kept;  // collinear candidates
  if (twice_area(k[0], k[1], third) < 0.0)
    std::swap(k[0], k[1]);
  k[kept.count++] = third;
  // Fourth point: the largest area added outside one edge of the triangle.
  const std::size_t fourth = stable_argmax(
      count,
      [&](std::size_t i) {
        double outside = 0.0;
        for (std::size_t e = 0; e < 3; ++e)
          outside = std::max(outside, -twice_area(k[e], k[(e + 1) % 3], i));
        return outside;
      },
      id, kRelativeTie, 0.0, 0.0);
  if (fourth != count)
    k[kept.count++] = fourth;
  return kept;
}

}  // namespace crush::collision::detail
