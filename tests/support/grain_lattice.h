// Test and benchmark fixtures: grains of the paper's shape placed for a pour. (The scene module
// will own deposition for real runs; this keeps tests and benchmarks on one definition.)
#pragma once

#include <cstdint>

#include "crush/dynamics/world.h"

namespace crush::testing {

// 5e-5 s, the paper's time step, in units of t_c = sqrt(l_c / a_c) = 0.050508 s.
inline constexpr double kPaperTimeStep = 5e-5 / 0.050508;

// `count` grains (a = 1, b = 0.9, c = 0.85 in units of l_c, 20 vertices, density 1) at rest on a
// loose square lattice of spacing 2.3 inside a cylinder of radius `radius` about the z axis,
// layer after layer from z = 1.2, each randomly oriented.
void add_lattice_of_grains(dynamics::World& world, int count, double radius, std::uint64_t seed);

// Largest z of any grain vertex.
double highest_vertex(const dynamics::World& world);

}  // namespace crush::testing
