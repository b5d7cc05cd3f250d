#include "crush/dynamics/body.h"

#include <algorithm>
#include <cmath>

#include "crush/geometry/enclosing_sphere.h"
#include "crush/geometry/mass_properties.h"

namespace crush::dynamics {

Eigen::Isometry3d Body::pose() const {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = orientation.toRotationMatrix();
  pose.translation() = position;
  return pose;
}

double Body::kinetic_energy() const {
  const Vec3 body_omega = orientation.conjugate() * angular_velocity;
  return 0.5 * mass * velocity.squaredNorm() +
         0.5 * body_omega.dot(principal_inertia.cwiseProduct(body_omega));
}

Vec3 Body::angular_momentum() const {
  const Vec3 body_omega = orientation.conjugate() * angular_velocity;
  return orientation * principal_inertia.cwiseProduct(body_omega);
}

Mat3 Body::inverse_world_inertia() const {
  if (kind != BodyKind::kDynamic)
    return Mat3::Zero();
  const Mat3 rotation = orientation.toRotationMatrix();
  return rotation * principal_inertia.cwiseInverse().asDiagonal() * rotation.transpose();
}

Result<Body> make_grain(const geometry::ConvexPolyhedron& world_shape, double density) {
  if (!(density > 0.0) || !std::isfinite(density)) {
    return Error::invalid_argument("density: must be finite and > 0");
  }
  const geometry::BodyFrame frame = geometry::body_frame(world_shape);
  auto shape =
      std::make_shared<GrainShape>(GrainShape{frame.shape_in_body, frame.mass_in_body.volume,
                                              frame.mass_in_body.principal_moments, 0.0, 0.0});
  for (const auto& v : shape->polyhedron.vertices()) {
    shape->bounding_radius = std::max(shape->bounding_radius, v.norm());
  }
  shape->diameter = geometry::diameter(shape->polyhedron);
  Body body;
  body.mass = density * shape->volume;
  body.principal_inertia = density * shape->principal_moments;
  body.position = frame.body_to_world.translation();
  body.orientation = Eigen::Quaterniond(frame.body_to_world.linear()).normalized();
  body.shape = std::move(shape);
  return body;
}

}  // namespace crush::dynamics
