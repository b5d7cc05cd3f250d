// Collision kernels: the narrow phase per pair by contact type, and the broad phase for packings
// of fragments (sizes over two decades) of 1 000 to 30 000 bodies.
#include <cmath>
#include <deque>
#include <numbers>
#include <vector>

#include <benchmark/benchmark.h>

#include "crush/collision/broad_phase.h"
#include "crush/collision/polyhedron_contact.h"
#include "crush/geometry/grain_generator.h"

namespace crush::collision {
namespace {

using geometry::ConvexPolyhedron;

Eigen::Isometry3d pose_at(const Vec3& translation,
                          const Eigen::Quaterniond& rotation = Eigen::Quaterniond::Identity()) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = rotation.toRotationMatrix();
  pose.translation() = translation;
  return pose;
}

Eigen::Quaterniond about(const Vec3& axis, double angle) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis.normalized()));
}

enum class CubeContact { kFaceFace, kEdgeFace, kVertexFace, kEdgeEdge, kSeparated };

// Two unit cubes touching by the named features with a gap of 0.001 (the separated pair: 0.2,
// beyond the alert distance but inside the bounding spheres' reach).
std::pair<PosedPolyhedron, PosedPolyhedron> cube_pair(const ConvexPolyhedron& cube,
                                                      CubeContact contact) {
  const double gap = 0.001;
  const double pi = std::numbers::pi;
  PosedPolyhedron lower;
  PosedPolyhedron upper;
  lower.update(cube, pose_at(Vec3::Zero()));
  switch (contact) {
    case CubeContact::kFaceFace:
      upper.update(cube, pose_at(Vec3(0.3, 0.2, 1.0 + gap), about(Vec3::UnitZ(), 0.3)));
      break;
    case CubeContact::kEdgeFace:
      upper.update(
          cube, pose_at(Vec3(0.3, 0.1, 0.5 + gap + std::sqrt(0.5)), about(Vec3::UnitX(), pi / 4)));
      break;
    case CubeContact::kVertexFace:
      upper.update(cube, pose_at(Vec3(0.1, -0.2, 0.5 + gap + std::sqrt(3.0) / 2),
                                 Eigen::Quaterniond::FromTwoVectors(
                                     Vec3(-1.0, -1.0, -1.0).normalized(), -Vec3::UnitZ())));
      break;
    case CubeContact::kEdgeEdge:
      lower.update(cube, pose_at(Vec3::Zero(), about(Vec3::UnitX(), pi / 4)));
      upper.update(
          cube, pose_at(Vec3(0.1, 0.2, 2.0 * std::sqrt(0.5) + gap), about(Vec3::UnitY(), pi / 4)));
      break;
    case CubeContact::kSeparated:
      upper.update(cube, pose_at(Vec3(0.3, 0.2, 1.2), about(Vec3::UnitZ(), 0.3)));
      break;
  }
  return {lower, upper};
}

void BM_NarrowPhaseCubes(benchmark::State& state, CubeContact contact, bool warm) {
  const ConvexPolyhedron cube = ConvexPolyhedron::box(1.0, 1.0, 1.0).value();
  const auto [a, b] = cube_pair(cube, contact);
  const NarrowPhaseSettings settings;
  const auto first = collide_polyhedra(a, b, settings);
  const Vec3 previous = first ? first->normal : Vec3(Vec3::UnitZ());
  int points = 0;
  for (auto _ : state) {
    const auto manifold = collide_polyhedra(a, b, settings, warm ? &previous : nullptr);
    benchmark::DoNotOptimize(manifold);
    points = manifold ? manifold->point_count : 0;
  }
  state.counters["points"] = points;
}
BENCHMARK_CAPTURE(BM_NarrowPhaseCubes, face_face, CubeContact::kFaceFace, false);
BENCHMARK_CAPTURE(BM_NarrowPhaseCubes, edge_face, CubeContact::kEdgeFace, false);
BENCHMARK_CAPTURE(BM_NarrowPhaseCubes, vertex_face, CubeContact::kVertexFace, false);
BENCHMARK_CAPTURE(BM_NarrowPhaseCubes, edge_edge, CubeContact::kEdgeEdge, false);
BENCHMARK_CAPTURE(BM_NarrowPhaseCubes, separated, CubeContact::kSeparated, false);
BENCHMARK_CAPTURE(BM_NarrowPhaseCubes, separated_warm, CubeContact::kSeparated, true);
BENCHMARK_CAPTURE(BM_NarrowPhaseCubes, face_face_warm, CubeContact::kFaceFace, true);

// Random 20-vertex grains (half-axes 1, 0.9, 0.85) at random poses, kept when in contact.
struct GrainPairs {
  std::deque<ConvexPolyhedron> shapes;  // stable addresses: the posed pairs point at them
  std::vector<std::pair<PosedPolyhedron, PosedPolyhedron>> pairs;
};

GrainPairs grain_pairs_in_contact(int count) {
  GrainPairs result;
  Rng rng(5);
  const geometry::EllipsoidGrainSpec spec{1.0, 0.9, 0.85, 20};
  const NarrowPhaseSettings settings;
  while (static_cast<int>(result.pairs.size()) < count) {
    result.shapes.push_back(geometry::random_ellipsoid_grain(spec, rng).value());
    result.shapes.push_back(geometry::random_ellipsoid_grain(spec, rng).value());
    const ConvexPolyhedron& shape_a = result.shapes[result.shapes.size() - 2];
    const ConvexPolyhedron& shape_b = result.shapes.back();
    for (int attempt = 0; attempt < 100; ++attempt) {
      PosedPolyhedron a;
      PosedPolyhedron b;
      a.update(shape_a, pose_at(Vec3::Zero(), geometry::random_rotation(rng)));
      const Vec3 direction = geometry::random_rotation(rng) * Vec3::UnitX();
      b.update(shape_b, pose_at(rng.uniform(1.6, 1.9) * direction, geometry::random_rotation(rng)));
      if (collide_polyhedra(a, b, settings)) {
        result.pairs.emplace_back(std::move(a), std::move(b));
        break;
      }
    }
  }
  return result;
}

void BM_NarrowPhaseRandomGrains(benchmark::State& state) {
  const GrainPairs grains = grain_pairs_in_contact(256);
  const NarrowPhaseSettings settings;
  std::size_t next = 0;
  double points = 0.0;
  for (auto _ : state) {
    const auto& [a, b] = grains.pairs[next];
    const auto manifold = collide_polyhedra(a, b, settings);
    benchmark::DoNotOptimize(manifold);
    points += manifold ? manifold->point_count : 0;
    next = (next + 1) % grains.pairs.size();
  }
  state.counters["points_per_pair"] =
      benchmark::Counter(points, benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_NarrowPhaseRandomGrains);

// Fragments: diameters log-uniform over [0.01, 1] (two decades), centres uniform (overlaps
// allowed) in a cylinder of height = diameter whose volume equals the bodies' sphere volume
// (nominal solid fraction 1, which gives about 9 box neighbours per body, as in a dense packing);
// boxes are the spheres' boxes, margins 5% of the diameter.
struct Packing {
  std::vector<Aabb> boxes;
  std::vector<double> margins;
};

Packing cylinder_packing(int count) {
  constexpr double kSolidFraction = 1.0;
  const double pi = std::numbers::pi;
  Rng rng(3);
  std::vector<double> diameters(static_cast<std::size_t>(count));
  double solid_volume = 0.0;
  for (double& d : diameters) {
    d = 0.01 * std::pow(100.0, rng.uniform());
    solid_volume += pi / 6.0 * d * d * d;
  }
  // pi r^2 (2 r) = solid_volume / fraction.
  const double radius = std::cbrt(solid_volume / kSolidFraction / (2.0 * pi));
  Packing packing;
  packing.boxes.reserve(std::size_t(count));
  for (double d : diameters) {
    Vec3 center;
    do {
      center = Vec3(rng.uniform(-radius, radius), rng.uniform(-radius, radius), 0.0);
    } while (center.head<2>().squaredNorm() > radius * radius);
    center.z() = rng.uniform(0.0, 2.0 * radius);
    const Vec3 half = Vec3::Constant(0.5 * d);
    packing.boxes.push_back({center - half, center + half});
    packing.margins.push_back(0.05 * d);
  }
  return packing;
}

void BM_BroadPhase(benchmark::State& state) {
  const Packing packing = cylinder_packing(static_cast<int>(state.range(0)));
  BroadPhase broad_phase;
  std::vector<std::pair<int, int>> pairs;
  broad_phase.find_pairs(packing.boxes, packing.margins, pairs);  // warm-up: buffers grow
  for (auto _ : state) {
    broad_phase.find_pairs(packing.boxes, packing.margins, pairs);
    benchmark::DoNotOptimize(pairs.data());
  }
  state.counters["pairs"] = static_cast<double>(pairs.size());
  state.counters["neighbours_per_body"] =
      2.0 * static_cast<double>(pairs.size()) / static_cast<double>(state.range(0));
  state.counters["bodies_per_second"] = benchmark::Counter(
      static_cast<double>(state.range(0)), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_BroadPhase)->Arg(1000)->Arg(10000)->Arg(30000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace crush::collision

BENCHMARK_MAIN();
