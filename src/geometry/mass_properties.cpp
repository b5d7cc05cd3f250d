#include "crush/geometry/mass_properties.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

namespace crush::geometry {
namespace {

// Makes the eigenvector basis unique and right-handed: the largest component of the first two
// axes is positive, the third is their cross product.
Mat3 canonical_axes(const Mat3& axes) {
  Mat3 result = axes;
  for (int k = 0; k < 2; ++k) {
    Eigen::Index largest = 0;
    result.col(k).cwiseAbs().maxCoeff(&largest);
    if (result(largest, k) < 0.0)
      result.col(k) = -result.col(k);
  }
  result.col(2) = result.col(0).cross(result.col(1)).normalized();
  return result;
}

}  // namespace

MassProperties mass_properties(const ConvexPolyhedron& polyhedron) {
  const auto& vertices = polyhedron.vertices();
  // A reference point inside the polyhedron keeps the tetrahedra well conditioned.
  Vec3 reference = Vec3::Zero();
  for (const Vec3& v : vertices)
    reference += v;
  reference /= static_cast<double>(vertices.size());

  Mat3 canonical;
  canonical << 2, 1, 1, 1, 2, 1, 1, 1, 2;
  double volume = 0.0;
  Vec3 first_moment = Vec3::Zero();
  Mat3 covariance = Mat3::Zero();  // integral of x x^T dV about `reference`
  for (const auto& face : polyhedron.faces()) {
    const Vec3 a = vertices[face[0]] - reference;
    for (std::size_t i = 1; i + 1 < face.size(); ++i) {
      Mat3 edges;
      edges.col(0) = a;
      edges.col(1) = vertices[face[i]] - reference;
      edges.col(2) = vertices[face[i + 1]] - reference;
      const double det = edges.determinant();
      volume += det / 6.0;
      first_moment += det / 24.0 * (edges.col(0) + edges.col(1) + edges.col(2));
      covariance += det / 120.0 * edges * canonical * edges.transpose();
    }
  }
  MassProperties mass;
  mass.volume = volume;
  const Vec3 offset = first_moment / volume;  // centroid relative to the reference
  mass.centroid = reference + offset;
  const Mat3 central_covariance = covariance - volume * offset * offset.transpose();
  mass.inertia = central_covariance.trace() * Mat3::Identity() - central_covariance;
  mass.inertia = 0.5 * (mass.inertia + mass.inertia.transpose()).eval();

  const Eigen::SelfAdjointEigenSolver<Mat3> solver(mass.inertia);
  mass.principal_moments = solver.eigenvalues();
  mass.principal_axes = canonical_axes(solver.eigenvectors());
  return mass;
}

BodyFrame body_frame(const ConvexPolyhedron& polyhedron) {
  const MassProperties mass = mass_properties(polyhedron);
  Eigen::Isometry3d body_to_world = Eigen::Isometry3d::Identity();
  body_to_world.linear() = mass.principal_axes;
  body_to_world.translation() = mass.centroid;
  MassProperties in_body;
  in_body.volume = mass.volume;
  in_body.principal_moments = mass.principal_moments;
  in_body.inertia = mass.principal_moments.asDiagonal();
  return {body_to_world, polyhedron.transformed(body_to_world.inverse()), in_body};
}

Vec3 principal_extents(const ConvexPolyhedron& polyhedron, const MassProperties& mass) {
  Vec3 lo = Vec3::Constant(INFINITY);
  Vec3 hi = Vec3::Constant(-INFINITY);
  for (const Vec3& v : polyhedron.vertices()) {
    const Vec3 local = mass.principal_axes.transpose() * (v - mass.centroid);
    lo = lo.cwiseMin(local);
    hi = hi.cwiseMax(local);
  }
  Vec3 extents = hi - lo;
  std::sort(extents.data(), extents.data() + 3);
  return extents;
}

}  // namespace crush::geometry
