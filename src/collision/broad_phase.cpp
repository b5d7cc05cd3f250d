#include "crush/collision/broad_phase.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace crush::collision {
namespace {

Aabb merged(const Aabb& a, const Aabb& b) { return {a.lo.cwiseMin(b.lo), a.hi.cwiseMax(b.hi)}; }

double half_perimeter(const Aabb& box) { return (box.hi - box.lo).sum(); }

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
  centers_.resize(boxes.size());
  order_.resize(boxes.size());
  for (int i = 0; i < count; ++i) {
    inflated_boxes_[i] = boxes[i].inflated(margins[i]);
    centers_[i] = 0.5 * (inflated_boxes_[i].lo + inflated_boxes_[i].hi);
    order_[i] = i;
  }
  nodes_.clear();
  nodes_.reserve(boxes.size());  // a median split has at most N - 1 inner nodes and N / 2 leaves
  build(0, count);
  slot_boxes_.resize(boxes.size());
  for (int slot = 0; slot < count; ++slot)
    slot_boxes_[slot] = inflated_boxes_[order_[slot]];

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
  Aabb box = inflated_boxes_[order_[first]];
  Aabb center_bounds{centers_[order_[first]], centers_[order_[first]]};
  for (int slot = first + 1; slot < first + count; ++slot) {
    const int body = order_[slot];
    box = merged(box, inflated_boxes_[body]);
    center_bounds.lo = center_bounds.lo.cwiseMin(centers_[body]);
    center_bounds.hi = center_bounds.hi.cwiseMax(centers_[body]);
  }
  nodes_[index].box = box;
  if (count <= kLeafSize) {
    nodes_[index].first = first;
    nodes_[index].count = count;
    return index;
  }
  int axis = 0;
  (center_bounds.hi - center_bounds.lo).maxCoeff(&axis);
  const int half = count / 2;
  const auto begin = order_.begin() + first;
  std::nth_element(begin, begin + half, begin + count, [&](int p, int q) {
    const double cp = centers_[p][axis];
    const double cq = centers_[q][axis];
    return cp < cq || (cp == cq && p < q);
  });
  build(first, half);  // the left child is index + 1
  const int right = build(first + half, count - half);
  nodes_[index].first = right;
  nodes_[index].count = 0;
  return index;
}

void BroadPhase::self_pairs(int node) {
  const Node& n = nodes_[node];
  if (n.count > 0) {
    for (int a = n.first; a < n.first + n.count; ++a) {
      for (int b = a + 1; b < n.first + n.count; ++b) {
        if (slot_boxes_[a].overlaps(slot_boxes_[b]))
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
  if (!a.box.overlaps(b.box))
    return;
  const bool a_leaf = a.count > 0;
  const bool b_leaf = b.count > 0;
  if (a_leaf && b_leaf) {
    leaf_pairs(a, b);
    return;
  }
  if (a_leaf || (!b_leaf && half_perimeter(b.box) > half_perimeter(a.box))) {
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
      if (box.overlaps(slot_boxes_[b]))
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
