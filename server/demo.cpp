#include "demo.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <ostream>
#include <vector>

#include "crush/geometry/enclosing_sphere.h"
#include "crush/geometry/grain_generator.h"
#include "crush/geometry/mass_properties.h"
#include "crush/geometry/plane_split.h"

namespace crush::server {
namespace {

using geometry::ConvexPolyhedron;

// Without contact forces there is no stress direction, so the demo splits every fragment across
// its longest direction (the n_I term of the paper's split plane, sec. 2.2).
Result<geometry::SplitResult> split_across_longest_axis(const ConvexPolyhedron& piece) {
  const geometry::MassProperties mass = geometry::mass_properties(piece);
  const geometry::Vec3 longest_axis = mass.principal_axes.col(0);
  return geometry::split(piece, geometry::Plane::through(mass.centroid, longest_axis));
}

void print_generation(std::ostream& out, int generation,
                      const std::vector<ConvexPolyhedron>& pieces, double initial_volume,
                      int refused) {
  std::vector<double> diameters;
  double volume = 0.0;
  for (const ConvexPolyhedron& piece : pieces) {
    diameters.push_back(geometry::diameter(piece));
    volume += piece.volume();
  }
  std::sort(diameters.begin(), diameters.end());
  const double median = diameters[diameters.size() / 2];
  out << std::setw(10) << generation << std::setw(10) << pieces.size() << std::fixed
      << std::setprecision(3) << std::setw(12) << 100.0 * diameters.front() << std::setw(12)
      << 100.0 * median << std::setw(12) << 100.0 * diameters.back() << std::scientific
      << std::setprecision(2) << std::setw(14) << std::abs(volume / initial_volume - 1.0)
      << std::setw(9) << refused << std::defaultfloat << '\n';
}

}  // namespace

int run_demo(const DemoSettings& settings, std::ostream& out, std::ostream& err) {
  Rng rng(settings.seed);
  const geometry::EllipsoidGrainSpec spec{settings.radius, 0.9 * settings.radius,
                                          0.85 * settings.radius, settings.vertex_count};
  if (Status valid = geometry::validate(spec); !valid) {
    err << "crushd demo: " << valid.error().message << '\n';
    return 2;
  }
  out << "crush demo: " << settings.grains << " grains (a = " << settings.radius
      << " m, b = 0.9 a, c = 0.85 a, " << settings.vertex_count << " vertices), seed "
      << settings.seed << ", split through the centroid across the longest axis\n";
  out << "generation    pieces   d_min[cm]   d_med[cm]   d_max[cm]  |dV/V| total  refused\n";

  std::vector<ConvexPolyhedron> pieces;
  double initial_volume = 0.0;
  for (int g = 0; g < settings.grains; ++g) {
    Result<ConvexPolyhedron> grain = geometry::random_ellipsoid_grain(spec, rng);
    if (!grain) {
      err << "crushd demo: grain " << g << ": " << grain.error().message << '\n';
      return 1;
    }
    initial_volume += grain->volume();
    pieces.push_back(std::move(grain).value());
  }
  print_generation(out, 0, pieces, initial_volume, 0);
  for (int generation = 1; generation <= settings.generations; ++generation) {
    std::vector<ConvexPolyhedron> next;
    int refused = 0;
    for (const ConvexPolyhedron& piece : pieces) {
      Result<geometry::SplitResult> children = split_across_longest_axis(piece);
      if (!children) {  // a degenerate split is refused: the piece survives whole
        ++refused;
        next.push_back(piece);
        continue;
      }
      next.push_back(std::move(children->behind));
      next.push_back(std::move(children->front));
    }
    pieces = std::move(next);
    print_generation(out, generation, pieces, initial_volume, refused);
  }
  return 0;
}

}  // namespace crush::server
