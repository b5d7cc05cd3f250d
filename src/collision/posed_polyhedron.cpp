#include <algorithm>

#include "crush/collision/contact.h"

namespace crush::collision {

void PosedPolyhedron::update(const geometry::ConvexPolyhedron& body_shape,
                             const Eigen::Isometry3d& pose) {
  shape = &body_shape;
  const auto& body_vertices = body_shape.vertices();
  vertices.resize(body_vertices.size());
  center = pose.translation();
  const Eigen::Matrix3d rotation = pose.linear();
  box.lo = Vec3::Constant(INFINITY);
  box.hi = Vec3::Constant(-INFINITY);
  double radius_squared = 0.0;
  for (std::size_t i = 0; i < body_vertices.size(); ++i) {
    const Vec3 offset = rotation * body_vertices[i];
    vertices[i] = center + offset;
    radius_squared = std::max(radius_squared, offset.squaredNorm());
    box.lo = box.lo.cwiseMin(vertices[i]);
    box.hi = box.hi.cwiseMax(vertices[i]);
  }
  bounding_radius = std::sqrt(radius_squared);
  const auto& body_planes = body_shape.face_planes();
  face_planes.resize(body_planes.size());
  for (std::size_t f = 0; f < body_planes.size(); ++f) {
    const Vec3 normal = rotation * body_planes[f].normal;
    face_planes[f] = {normal, body_planes[f].offset + normal.dot(center)};
  }
}

}  // namespace crush::collision
