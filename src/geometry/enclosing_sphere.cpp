#include "crush/geometry/enclosing_sphere.h"

#include <vector>

#include <CGAL/Min_sphere_of_points_d_traits_3.h>
#include <CGAL/Min_sphere_of_spheres_d.h>
#include <CGAL/Simple_cartesian.h>

namespace crush::geometry {

Sphere min_enclosing_sphere(std::span<const Vec3> points) {
  using Kernel = CGAL::Simple_cartesian<double>;
  using Traits = CGAL::Min_sphere_of_points_d_traits_3<Kernel, double>;
  using MinSphere = CGAL::Min_sphere_of_spheres_d<Traits>;
  std::vector<Kernel::Point_3> cgal_points;
  cgal_points.reserve(points.size());
  for (const Vec3& p : points)
    cgal_points.emplace_back(p.x(), p.y(), p.z());
  MinSphere sphere(cgal_points.begin(), cgal_points.end());
  Sphere result;
  if (sphere.is_empty())
    return result;
  auto center = sphere.center_cartesian_begin();
  for (int k = 0; k < 3; ++k, ++center)
    result.center[k] = *center;
  result.radius = sphere.radius();
  return result;
}

}  // namespace crush::geometry
