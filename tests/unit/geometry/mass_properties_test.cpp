#include "crush/geometry/mass_properties.h"

#include <cmath>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "crush/geometry/enclosing_sphere.h"
#include "crush/geometry/grain_generator.h"

namespace crush::geometry {
namespace {

Eigen::Isometry3d some_rigid_motion() {
  Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
  motion.rotate(Eigen::AngleAxisd(1.1, Vec3(-0.3, 0.8, 0.5).normalized()));
  motion.pretranslate(Vec3(0.4, -1.5, 2.25));
  return motion;
}

void expect_matrix_near(const Mat3& actual, const Mat3& expected, double tolerance) {
  EXPECT_LT((actual - expected).norm(), tolerance) << "actual\n"
                                                   << actual << "\nexpected\n"
                                                   << expected;
}

TEST(MassProperties, BoxMatchesClosedForm) {
  const double lx = 1.0, ly = 2.0, lz = 3.0;
  Result<ConvexPolyhedron> box = ConvexPolyhedron::box(lx, ly, lz);
  ASSERT_TRUE(box.ok());
  const Eigen::Isometry3d motion = some_rigid_motion();
  const MassProperties mass = mass_properties(box->transformed(motion));
  const double volume = lx * ly * lz;
  EXPECT_NEAR(mass.volume, volume, 1e-13);
  EXPECT_LT((mass.centroid - motion.translation()).norm(), 1e-13);
  const Mat3 body = Vec3(volume * (ly * ly + lz * lz) / 12.0, volume * (lx * lx + lz * lz) / 12.0,
                         volume * (lx * lx + ly * ly) / 12.0)
                        .asDiagonal();
  const Mat3 rotation = motion.linear();
  expect_matrix_near(mass.inertia, rotation * body * rotation.transpose(), 1e-12);
  EXPECT_NEAR(mass.principal_moments[0], body(2, 2), 1e-12);
  EXPECT_NEAR(mass.principal_moments[2], body(0, 0), 1e-12);
  // The axis of least inertia is the box's longest (z) direction.
  EXPECT_NEAR(std::abs(mass.principal_axes.col(0).dot(rotation.col(2))), 1.0, 1e-12);
  EXPECT_NEAR(mass.principal_axes.determinant(), 1.0, 1e-12);
}

TEST(MassProperties, RegularTetrahedronMatchesClosedForm) {
  const std::vector<Vec3> corners{{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
  Result<ConvexPolyhedron> tetrahedron = ConvexPolyhedron::hull(corners);
  ASSERT_TRUE(tetrahedron.ok());
  const Eigen::Isometry3d motion = some_rigid_motion();
  const MassProperties mass = mass_properties(tetrahedron->transformed(motion));
  const double edge = 2.0 * std::numbers::sqrt2;
  const double volume = edge * edge * edge / (6.0 * std::numbers::sqrt2);  // 8/3
  EXPECT_NEAR(mass.volume, volume, 1e-13);
  EXPECT_LT((mass.centroid - motion.translation()).norm(), 1e-13);
  // Isotropic: I = m s^2 / 20 about every axis through the centroid.
  expect_matrix_near(mass.inertia, volume * edge * edge / 20.0 * Mat3::Identity(), 1e-12);
}

TEST(MassProperties, RegularOctahedronMatchesClosedForm) {
  const std::vector<Vec3> corners{{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},
                                  {0, -1, 0}, {0, 0, 1},  {0, 0, -1}};
  Result<ConvexPolyhedron> octahedron = ConvexPolyhedron::hull(corners);
  ASSERT_TRUE(octahedron.ok());
  EXPECT_EQ(octahedron->faces().size(), 8u);
  EXPECT_EQ(octahedron->edges().size(), 12u);
  const Eigen::Isometry3d motion = some_rigid_motion();
  const MassProperties mass = mass_properties(octahedron->transformed(motion));
  const double edge = std::numbers::sqrt2;
  const double volume = std::numbers::sqrt2 / 3.0 * edge * edge * edge;  // 4/3
  EXPECT_NEAR(mass.volume, volume, 1e-13);
  EXPECT_LT((mass.centroid - motion.translation()).norm(), 1e-13);
  expect_matrix_near(mass.inertia, volume * edge * edge / 10.0 * Mat3::Identity(), 1e-12);
}

TEST(MassProperties, BodyFrameHasCentroidAtOriginAndDiagonalInertia) {
  Rng rng(7);
  Result<ConvexPolyhedron> grain = random_ellipsoid_grain({1.0, 0.9, 0.85, 30}, rng);
  ASSERT_TRUE(grain.ok());
  const ConvexPolyhedron moved = grain->transformed(some_rigid_motion());
  const BodyFrame frame = body_frame(moved);
  const MassProperties recomputed = mass_properties(frame.shape_in_body);
  EXPECT_LT(recomputed.centroid.norm(), 1e-13);
  const double scale = recomputed.inertia.norm();
  Mat3 off_diagonal = recomputed.inertia;
  off_diagonal.diagonal().setZero();
  EXPECT_LT(off_diagonal.norm(), 1e-12 * scale);
  EXPECT_NEAR(recomputed.inertia(0, 0), frame.mass_in_body.principal_moments[0], 1e-12 * scale);
  // Mapping the body shape back reproduces the polyhedron.
  const ConvexPolyhedron back = frame.shape_in_body.transformed(frame.body_to_world);
  for (std::size_t i = 0; i < back.vertices().size(); ++i) {
    EXPECT_LT((back.vertices()[i] - moved.vertices()[i]).norm(), 1e-13);
  }
}

TEST(MassProperties, PrincipalExtentsOfABoxAreItsSortedEdges) {
  Result<ConvexPolyhedron> box = ConvexPolyhedron::box(3.0, 1.0, 2.0);
  ASSERT_TRUE(box.ok());
  const ConvexPolyhedron moved = box->transformed(some_rigid_motion());
  const Vec3 extents = principal_extents(moved, mass_properties(moved));
  EXPECT_NEAR(extents[0], 1.0, 1e-12);
  EXPECT_NEAR(extents[1], 2.0, 1e-12);
  EXPECT_NEAR(extents[2], 3.0, 1e-12);
}

TEST(MassProperties, DenseEllipsoidHullApproachesTheEllipsoid) {
  const EllipsoidGrainSpec spec{1.0, 0.8, 0.6, 2000};
  Rng rng(2024);
  Result<ConvexPolyhedron> grain = random_ellipsoid_grain(spec, rng);
  ASSERT_TRUE(grain.ok()) << grain.error().message;
  const MassProperties mass = mass_properties(*grain);
  const double ellipsoid_volume = 4.0 / 3.0 * std::numbers::pi * spec.a * spec.b * spec.c;
  EXPECT_LT(mass.volume, ellipsoid_volume);  // an inscribed hull
  EXPECT_NEAR(mass.volume / ellipsoid_volume, 1.0, 0.01);
  EXPECT_LT(mass.centroid.norm(), 0.01 * spec.a);
  // Least inertia about the longest half-axis a (x), most about the shortest c (z).
  EXPECT_GT(std::abs(mass.principal_axes.col(0).x()), 0.995);
  EXPECT_GT(std::abs(mass.principal_axes.col(1).y()), 0.995);
  EXPECT_GT(std::abs(mass.principal_axes.col(2).z()), 0.995);
  // Solid ellipsoid: I_x = m (b^2 + c^2) / 5.
  EXPECT_NEAR(
      mass.principal_moments[0] / (ellipsoid_volume * (spec.b * spec.b + spec.c * spec.c) / 5.0),
      1.0, 0.02);
  // The minimal enclosing sphere of the points has radius a (up to sampling near the tips).
  const double d = diameter(*grain);
  EXPECT_LE(d, 2.0 * spec.a * (1.0 + 1e-12));
  EXPECT_GT(d, 2.0 * spec.a * 0.99);
}

TEST(EnclosingSphere, ContainsAllPointsAndIsTightForATetrahedron) {
  const std::vector<Vec3> corners{{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
  const Sphere sphere = min_enclosing_sphere(corners);
  EXPECT_NEAR(sphere.radius, std::sqrt(3.0), 1e-12);
  EXPECT_LT(sphere.center.norm(), 1e-12);
  // A segment's enclosing sphere has the segment as diameter even with points inside.
  const std::vector<Vec3> segment{{0, 0, 0}, {2, 0, 0}, {1, 0.1, 0}, {1.5, 0, 0.2}};
  EXPECT_NEAR(min_enclosing_sphere(segment).radius, 1.0, 1e-12);
}

}  // namespace
}  // namespace crush::geometry
