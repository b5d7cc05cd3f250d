// Broad phase: the candidate pairs of bodies for the narrow phase.
//
// Choice. Fragments make body sizes span two decades or more, so a uniform grid is either too
// coarse for the fragments or too fine for the grains; a bounding volume hierarchy adapts to any
// size distribution. Each call rebuilds the tree over the boxes inflated by their margins (the
// bodies move every step, and a rebuild costs about as much as a refit of a tree that degrades):
//  - bodies sorted once along a Morton (Z-order) curve of their box centres (63-bit codes), then
//    the sorted range split at its middle recursively (a linear BVH, Lauterbach et al. 2009),
//    leaves of at most kLeafSize bodies, node boxes merged bottom-up; nodes in flat arrays in
//    depth-first order (left child next to its parent), leaf boxes stored contiguously;
//  - pairs by a dual traversal of the tree against itself (self(n) = self(left) + self(right) +
//    cross(left, right); cross descends the larger node while the two boxes overlap), which
//    visits each unordered pair once, so no duplicate removal is needed;
//  - pairs then ordered by (i, j) with a counting sort on i, so the output does not depend on
//    the traversal and a step is reproducible.
// Complexity: O(N log N) to build (one sort of integer keys, then O(N)); O(N log N + P) to query
// for P pairs when each box overlaps a bounded number of others (dense granular packings). All
// buffers are members and keep their capacity, so repeated calls do not allocate once they have
// seen the largest input.
#pragma once

#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "crush/collision/contact.h"

namespace crush::collision {

class BroadPhase {
 public:
  // Candidate pairs (i < j) whose boxes, each inflated by its own margin, overlap.
  // boxes and margins are indexed by body; results in a deterministic order (sorted by (i, j)).
  void find_pairs(std::span<const Aabb> boxes, std::span<const double> margins,
                  std::vector<std::pair<int, int>>& pairs);

 private:
  static constexpr int kLeafSize = 4;

  // Node boxes in single precision, rounded outwards (conservative); the leaf test is exact.
  struct Node {
    Eigen::Vector3f lo;
    Eigen::Vector3f hi;
    int first = 0;  // leaf: first slot in order_; inner: index of the right child
    int count = 0;  // leaf: number of bodies (> 0); inner: 0
  };

  int build(int first, int count);
  void self_pairs(int node);
  void cross_pairs(int node_a, int node_b);
  void leaf_pairs(const Node& leaf_a, const Node& leaf_b);
  void add_pair(int slot_a, int slot_b);

  std::vector<Node> nodes_;
  std::vector<int> order_;                                   // body index of each leaf slot
  std::vector<Aabb> slot_boxes_;                             // inflated box of each leaf slot
  std::vector<Aabb> inflated_boxes_;                         // inflated box of each body
  std::vector<std::pair<std::uint64_t, int>> morton_order_;  // (code, body), sorted
  std::vector<std::pair<int, int>> unsorted_;
  std::vector<int> bucket_starts_;
};

}  // namespace crush::collision
