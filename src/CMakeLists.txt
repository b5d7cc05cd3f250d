crush_module(common
  SOURCES common/result.cpp common/random.cpp)

# CGAL is a private dependency: no public geometry header includes it.
crush_module(geometry
  SOURCES geometry/convex_polyhedron.cpp geometry/mass_properties.cpp
          geometry/enclosing_sphere.cpp geometry/plane_split.cpp geometry/grain_generator.cpp
  PUBLIC_DEPS crush::common Eigen3::Eigen
  PRIVATE_DEPS CGAL::CGAL)

crush_module(collision
  SOURCES collision/posed_polyhedron.cpp collision/wall_contact.cpp
          collision/polyhedron_contact.cpp collision/broad_phase.cpp
  PUBLIC_DEPS crush::geometry)

crush_module(dynamics
  SOURCES dynamics/body.cpp dynamics/contact_problem.cpp dynamics/nsgs.cpp dynamics/world.cpp
  PUBLIC_DEPS crush::collision)

crush_module(fracture
  SOURCES fracture/fracture.cpp
  PUBLIC_DEPS crush::dynamics)
