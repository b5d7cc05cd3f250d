// Geometry kernels: grain generation (hull), mass properties, enclosing sphere, centroid split.
#include <benchmark/benchmark.h>

#include "crush/geometry/enclosing_sphere.h"
#include "crush/geometry/grain_generator.h"
#include "crush/geometry/mass_properties.h"
#include "crush/geometry/plane_split.h"

namespace crush::geometry {
namespace {

ConvexPolyhedron sample_grain(int vertex_count) {
  Rng rng(17);
  return random_ellipsoid_grain({1.0, 0.9, 0.85, vertex_count}, rng).value();
}

void BM_RandomGrain(benchmark::State& state) {
  Rng rng(1);
  const EllipsoidGrainSpec spec{1.0, 0.9, 0.85, static_cast<int>(state.range(0))};
  for (auto _ : state)
    benchmark::DoNotOptimize(random_ellipsoid_grain(spec, rng));
}
BENCHMARK(BM_RandomGrain)->Arg(20)->Arg(100)->Arg(2000);

void BM_MassProperties(benchmark::State& state) {
  const ConvexPolyhedron grain = sample_grain(static_cast<int>(state.range(0)));
  for (auto _ : state)
    benchmark::DoNotOptimize(mass_properties(grain));
}
BENCHMARK(BM_MassProperties)->Arg(20)->Arg(100);

void BM_EnclosingSphere(benchmark::State& state) {
  const ConvexPolyhedron grain = sample_grain(static_cast<int>(state.range(0)));
  for (auto _ : state)
    benchmark::DoNotOptimize(diameter(grain));
}
BENCHMARK(BM_EnclosingSphere)->Arg(20)->Arg(100);

void BM_CentroidSplit(benchmark::State& state) {
  const ConvexPolyhedron grain = sample_grain(static_cast<int>(state.range(0)));
  const MassProperties mass = mass_properties(grain);
  const Plane plane = Plane::through(mass.centroid, mass.principal_axes.col(0));
  for (auto _ : state)
    benchmark::DoNotOptimize(split(grain, plane));
}
BENCHMARK(BM_CentroidSplit)->Arg(20)->Arg(100);

}  // namespace
}  // namespace crush::geometry

BENCHMARK_MAIN();
