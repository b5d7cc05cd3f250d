// A rigid convex grain (or fragment): shape in its principal body frame, mass properties and
// state. Units are whatever the caller uses consistently (the scene module works in the paper's
// non-dimensional units: l_c = 0.025 m, rho_c = 2500 kg/m^3, a_c = 9.8 m/s^2).
#pragma once

#include <cstdint>
#include <memory>

#include <Eigen/Geometry>

#include "crush/common/result.h"
#include "crush/geometry/convex_polyhedron.h"

namespace crush::dynamics {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

enum class BodyKind {
  kDynamic,    // moved by forces and contacts
  kKinematic,  // moves with its prescribed velocity, infinite mass
  kFixed,      // never moves
};

// Shape data shared by a body and its checkpoints: the polyhedron in its principal frame
// (centroid at the origin, axes along the principal axes of inertia).
struct GrainShape {
  geometry::ConvexPolyhedron polyhedron;
  double volume = 0.0;
  Vec3 principal_moments = Vec3::Zero();  // per unit density, body frame
  double bounding_radius = 0.0;           // max |vertex|
  double diameter = 0.0;                  // of the minimal enclosing sphere (the paper's d)
};

struct Body {
  std::uint64_t id = 0;  // assigned by World::add_body / replace_body, unique within a world
  std::shared_ptr<const GrainShape> shape;
  BodyKind kind = BodyKind::kDynamic;
  double mass = 0.0;                      // > 0 for dynamic bodies
  Vec3 principal_inertia = Vec3::Zero();  // body frame, mass-weighted

  Vec3 position = Vec3::Zero();                                     // centre of mass, world
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  // body -> world
  Vec3 velocity = Vec3::Zero();                                     // world
  Vec3 angular_velocity = Vec3::Zero();                             // world
  Vec3 applied_force = Vec3::Zero();  // constant external force besides gravity, world

  Eigen::Isometry3d pose() const;
  double kinetic_energy() const;
  Vec3 angular_momentum() const;  // world, about the centre of mass
  Mat3 inverse_world_inertia() const;
};

// A dynamic body from a polyhedron given in world coordinates (its current placement) and a
// density > 0. Errors name the bad argument.
Result<Body> make_grain(const geometry::ConvexPolyhedron& world_shape, double density);

}  // namespace crush::dynamics
