#include "crush/collision/broad_phase.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace crush::collision {
namespace {

bool overlaps(const Aabb& a, const Aabb& b) {
  return (a.lo.x() <= b.hi.x()) & (b.lo.x() <= a.hi.x()) & (a.lo.y() <= b.hi.y()) &
         (b.lo.y() <= a.hi.y()) & (a.lo.z() <= b.hi.z()) & (b.lo.z() <= a.hi.z());
}

template <typename NodeBox>
bool node_overlaps(const NodeBox& a, const NodeBox& b) {
  return (a.lo.x() <= b.hi.x()) & (b.lo.x() <= a.hi.x()) & (a.lo.y() <= b.hi.y()) &
         (b.lo.y() <= a.hi.y()) & (a.lo.z() <= b.hi.z()) & (b.lo.z() <= a.hi.z());
}

template <typename NodeBox>
float half_perimeter(const NodeBox& box) {
  return (box.hi - box.lo).sum();
}

float round_down(double x) {
  const float f = static_cast<float>(x);
  return static_cast<double>(f) > x ? std::nextafter(f, -INFINITY) : f;
}
float round_up(double x) {
  const float f = static_cast<float>(x);
  return static_cast<double>(f) < x ? std::nextafter(f, INFINITY) : f;
}

// Spreads the low 21 bits of x to every third bit (bit i goes to bit 3 i).
std::uint64_t spread_bits(std::uint64_t x) {
  x &= 0x1fffff;
  x = (x | x << 32) & 0x1f00000000ffffULL;
  x = (x | x << 16) & 0x1f0000ff0000ffULL;
  x = (x | x << 8) & 0x100f00f00f00f00fULL;
  x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
  x = (x | x << 2) & 0x1249249249249249ULL;
  return x;
}

}  // namespace

void BroadPhase::find_pairs(std::span<const Aabb> boxes, std::span<const double> margins,
                            std::vector<std::pair<int, int>>& pairs) {
  assert(boxes.size() == margins.size());
  pairs.clear();
  unsorted_.clear();
  const int count = static_cast<int>(boxes.size());
  if (count < 2)
    return;

  inflated_boxes_.resize(boxes.size());
  Vec3 center_lo = Vec3::Constant(INFINITY);
  Vec3 center_hi = Vec3::Constant(-INFINITY);
  for (int i = 0; i < count; ++i) {
    inflated_boxes_[i] = boxes[i].inflated(margins[i]);
    const Vec3 center = 0.5 * (inflated_boxes_[i].lo + inflated_boxes_[i].hi);
    center_lo = center_lo.cwiseMin(center);
    center_hi = center_hi.cwiseMax(center);
  }
  // Morton codes on a 2^21 grid over the centres' bounds.
  const double cells = double((1 << 21) - 1);
  const Vec3 extent = (center_hi - center_lo).cwiseMax(Vec3::Constant(1e-300));
  morton_order_.resize(boxes.size());
  for (int i = 0; i < count; ++i) {
    const Vec3 unit =
        (0.5 * (inflated_boxes_[i].lo + inflated_boxes_[i].hi) - center_lo).cwiseQuotient(extent);
    std::uint64_t code = 0;
    for (int axis = 0; axis < 3; ++axis) {
      const auto cell = static_cast<std::uint64_t>(std::clamp(unit[axis], 0.0, 1.0) * cells);
      code |= spread_bits(cell) << axis;
    }
    morton_order_[i] = {code, i};
  }
  std::sort(morton_order_.begin(), morton_order_.end());
  order_.resize(boxes.size());
  slot_boxes_.resize(boxes.size());
  for (int slot = 0; slot < count; ++slot) {
    order_[slot] = morton_order_[slot].second;
    slot_boxes_[slot] = inflated_boxes_[order_[slot]];
  }
  nodes_.clear();
  nodes_.reserve(boxes.size());  // a middle split has at most N - 1 inner nodes and N / 2 leaves
  build(0, count);

  self_pairs(0);

  // Counting sort on i, then sort each (short) bucket on j.
  bucket_starts_.assign(std::size_t(count) + 1, 0);
  for (const auto& [i, j] : unsorted_)
    ++bucket_starts_[std::size_t(i) + 1];
  for (int i = 0; i < count; ++i)
    bucket_starts_[i + 1] += bucket_starts_[i];
  pairs.resize(unsorted_.size());
  for (const auto& pair : unsorted_)
    pairs[std::size_t(bucket_starts_[pair.first]++)] = pair;
  auto begin = pairs.begin();
  for (int i = 0; i < count; ++i) {
    // After the scatter, bucket_starts_[i] is the end of bucket i.
    const auto end = pairs.begin() + bucket_starts_[i];
    std::sort(begin, end);
    begin = end;
  }
}

int BroadPhase::build(int first, int count) {
  const int index = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  if (count <= kLeafSize) {
    Aabb box = slot_boxes_[first];
    for (int slot = first + 1; slot < first + count; ++slot) {
      box.lo = box.lo.cwiseMin(slot_boxes_[slot].lo);
      box.hi = box.hi.cwiseMax(slot_boxes_[slot].hi);
    }
    Node& leaf = nodes_[index];
    for (int axis = 0; axis < 3; ++axis) {
      leaf.lo[axis] = round_down(box.lo[axis]);
      leaf.hi[axis] = round_up(box.hi[axis]);
    }
    leaf.first = first;
    leaf.count = count;
    return index;
  }
  const int half = count / 2;
  const int left = build(first, half);  // == index + 1
  const int right = build(first + half, count - half);
  Node& node = nodes_[index];
  node.lo = nodes_[left].lo.cwiseMin(nodes_[right].lo);
  node.hi = nodes_[left].hi.cwiseMax(nodes_[right].hi);
  node.first = right;
  node.count = 0;
  return index;
}

void BroadPhase::self_pairs(int node) {
  const Node& n = nodes_[node];
  if (n.count > 0) {
    for (int a = n.first; a < n.first + n.count; ++a) {
      for (int b = a + 1; b < n.first + n.count; ++b) {
        if (overlaps(slot_boxes_[a], slot_boxes_[b]))
          add_pair(a, b);
      }
    }
    return;
  }
  const int left = node + 1;
  const int right = n.first;
  self_pairs(left);
  self_pairs(right);
  cross_pairs(left, right);
}

void BroadPhase::cross_pairs(int node_a, int node_b) {
  const Node& a = nodes_[node_a];
  const Node& b = nodes_[node_b];
  if (!node_overlaps(a, b))
    return;
  const bool a_leaf = a.count > 0;
  const bool b_leaf = b.count > 0;
  if (a_leaf && b_leaf) {
    leaf_pairs(a, b);
    return;
  }
  if (a_leaf || (!b_leaf && half_perimeter(b) > half_perimeter(a))) {
    cross_pairs(node_a, node_b + 1);
    cross_pairs(node_a, b.first);
  } else {
    cross_pairs(node_a + 1, node_b);
    cross_pairs(a.first, node_b);
  }
}

void BroadPhase::leaf_pairs(const Node& leaf_a, const Node& leaf_b) {
  for (int a = leaf_a.first; a < leaf_a.first + leaf_a.count; ++a) {
    const Aabb& box = slot_boxes_[a];
    for (int b = leaf_b.first; b < leaf_b.first + leaf_b.count; ++b) {
      if (overlaps(box, slot_boxes_[b]))
        add_pair(a, b);
    }
  }
}

void BroadPhase::add_pair(int slot_a, int slot_b) {
  const int i = order_[slot_a];
  const int j = order_[slot_b];
  unsorted_.emplace_back(std::min(i, j), std::max(i, j));
}

}  // namespace crush::collision
