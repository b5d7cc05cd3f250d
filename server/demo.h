// The first-run demo: generate grains, split them through the centroid generation by generation
// and print the fragment sizes.
#pragma once

#include <cstdint>
#include <iosfwd>

namespace crush::server {

struct DemoSettings {
  int grains = 3;         // grains generated, [1, 1000]
  int generations = 6;    // centroid splits applied to every fragment, [0, 14]
  int vertex_count = 20;  // points per grain on the ellipsoid, [4, 1000]
  double radius = 0.025;  // largest half-axis a in metres (paper: 0.025), (0, 10]
  std::uint64_t seed = 1;
};

// Returns the process exit code (0 on success); prints a table to `out`, errors to `err`.
int run_demo(const DemoSettings& settings, std::ostream& out, std::ostream& err);

}  // namespace crush::server
