#include "crush/collision/broad_phase.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "crush/common/random.h"

namespace crush::collision {
namespace {

using Pairs = std::vector<std::pair<int, int>>;

Pairs brute_force_pairs(const std::vector<Aabb>& boxes, const std::vector<double>& margins) {
  Pairs pairs;
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    for (std::size_t j = i + 1; j < boxes.size(); ++j) {
      if (boxes[i].inflated(margins[i]).overlaps(boxes[j].inflated(margins[j])))
        pairs.emplace_back(static_cast<int>(i), static_cast<int>(j));
    }
  }
  return pairs;
}

struct Scene {
  std::vector<Aabb> boxes;
  std::vector<double> margins;
};

// Boxes whose sizes are log-uniform over two decades, [0.01, 1], with centres uniform in a cube
// of side `extent`; margins 5% of the size.
Scene random_scene(int count, double extent, Rng& rng) {
  Scene scene;
  for (int i = 0; i < count; ++i) {
    const double size = 0.01 * std::pow(100.0, rng.uniform());
    const Vec3 center(rng.uniform(0.0, extent), rng.uniform(0.0, extent), rng.uniform(0.0, extent));
    const Vec3 half = 0.5 * size * Vec3(rng.uniform(0.5, 1.0), rng.uniform(0.5, 1.0), 1.0);
    scene.boxes.push_back({center - half, center + half});
    scene.margins.push_back(0.05 * size);
  }
  return scene;
}

TEST(BroadPhase, MatchesBruteForceForBoxesOfMixedSizes) {
  Rng rng(7);
  BroadPhase broad_phase;
  Pairs pairs;
  for (double extent : {0.5, 1.0, 3.0}) {
    const Scene scene = random_scene(2000, extent, rng);
    broad_phase.find_pairs(scene.boxes, scene.margins, pairs);
    const Pairs expected = brute_force_pairs(scene.boxes, scene.margins);
    EXPECT_GT(expected.size(), 100u);
    EXPECT_EQ(pairs, expected) << "extent " << extent;
  }
}

TEST(BroadPhase, MarginsCountForEachBodySeparately) {
  // Boxes 1.0 apart: they pair only when the sum of the margins reaches the gap.
  const std::vector<Aabb> boxes = {{Vec3(0, 0, 0), Vec3(1, 1, 1)}, {Vec3(2, 0, 0), Vec3(3, 1, 1)}};
  BroadPhase broad_phase;
  Pairs pairs;
  broad_phase.find_pairs(boxes, std::vector<double>{0.4, 0.5}, pairs);
  EXPECT_TRUE(pairs.empty());
  broad_phase.find_pairs(boxes, std::vector<double>{0.5, 0.5}, pairs);
  EXPECT_EQ(pairs, (Pairs{{0, 1}}));
  broad_phase.find_pairs(boxes, std::vector<double>{0.9, 0.1}, pairs);
  EXPECT_EQ(pairs, (Pairs{{0, 1}}));
}

TEST(BroadPhase, EmptyAndSingleBodyGiveNoPairs) {
  BroadPhase broad_phase;
  Pairs pairs = {{3, 4}};
  broad_phase.find_pairs({}, {}, pairs);
  EXPECT_TRUE(pairs.empty());
  const std::vector<Aabb> one = {{Vec3::Zero(), Vec3::Ones()}};
  pairs = {{3, 4}};
  broad_phase.find_pairs(one, std::vector<double>{0.1}, pairs);
  EXPECT_TRUE(pairs.empty());
}

TEST(BroadPhase, AllOverlappingBoxesGiveEveryPair) {
  // Identical centres too: the median split must still terminate.
  const int count = 57;
  std::vector<Aabb> boxes(count, Aabb{Vec3::Zero(), Vec3::Ones()});
  for (int i = 0; i < count; i += 3)
    boxes[std::size_t(i)] = {Vec3::Constant(0.1 * i / count),
                             Vec3::Constant(1.0 + 0.1 * i / count)};
  BroadPhase broad_phase;
  Pairs pairs;
  broad_phase.find_pairs(boxes, std::vector<double>(count, 0.0), pairs);
  ASSERT_EQ(pairs.size(), std::size_t(count * (count - 1) / 2));
  std::size_t k = 0;
  for (int i = 0; i < count; ++i) {
    for (int j = i + 1; j < count; ++j)
      EXPECT_EQ(pairs[k++], std::make_pair(i, j));
  }
}

TEST(BroadPhase, OutputIsSortedAndRepeatable) {
  Rng rng(11);
  const Scene scene = random_scene(3000, 1.0, rng);
  BroadPhase first;
  BroadPhase reused;
  Pairs a;
  Pairs b;
  first.find_pairs(scene.boxes, scene.margins, a);
  // A reused instance gives the same answer after working on another input.
  const Scene other = random_scene(500, 0.3, rng);
  reused.find_pairs(other.boxes, other.margins, b);
  reused.find_pairs(scene.boxes, scene.margins, b);
  EXPECT_EQ(a, b);
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_LT(a[k].first, a[k].second);
    if (k > 0) {
      EXPECT_LT(a[k - 1], a[k]);
    }
  }
}

}  // namespace
}  // namespace crush::collision
