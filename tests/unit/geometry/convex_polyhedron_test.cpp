#include "crush/geometry/convex_polyhedron.h"

#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

namespace crush::geometry {
namespace {

std::vector<Vec3> unit_cube_corners() {
  std::vector<Vec3> corners;
  for (double x : {0.0, 1.0}) {
    for (double y : {0.0, 1.0}) {
      for (double z : {0.0, 1.0})
        corners.emplace_back(x, y, z);
    }
  }
  return corners;
}

TEST(ConvexPolyhedron, CubeHullHasSixQuadFacesTwelveEdgesEightVertices) {
  Result<ConvexPolyhedron> cube = ConvexPolyhedron::hull(unit_cube_corners());
  ASSERT_TRUE(cube.ok()) << cube.error().message;
  EXPECT_EQ(cube->vertices().size(), 8u);
  EXPECT_EQ(cube->faces().size(), 6u);
  EXPECT_EQ(cube->edges().size(), 12u);
  EXPECT_EQ(cube->euler_characteristic(), 2);
  for (const auto& face : cube->faces())
    EXPECT_EQ(face.size(), 4u);
  EXPECT_NEAR(cube->volume(), 1.0, 1e-14);
  EXPECT_TRUE(cube->validate().ok());
}

TEST(ConvexPolyhedron, FaceNormalsPointOutwardsAndFacesAreCounterClockwise) {
  Result<ConvexPolyhedron> cube = ConvexPolyhedron::hull(unit_cube_corners());
  ASSERT_TRUE(cube.ok());
  const Vec3 center(0.5, 0.5, 0.5);
  for (std::size_t f = 0; f < cube->faces().size(); ++f) {
    const auto& face = cube->faces()[f];
    const auto& v = cube->vertices();
    const Vec3 right_hand = (v[face[1]] - v[face[0]]).cross(v[face[2]] - v[face[1]]);
    const Plane& plane = cube->face_planes()[f];
    EXPECT_GT(right_hand.dot(plane.normal), 0.0);
    EXPECT_LT(plane.signed_distance(center), 0.0);
    EXPECT_NEAR(plane.signed_distance(center), -0.5, 1e-14);
  }
}

TEST(ConvexPolyhedron, PointsOnEdgesFacesAndInsideAreNotVertices) {
  std::vector<Vec3> points = unit_cube_corners();
  points.emplace_back(0.5, 0.0, 0.0);  // on an edge
  points.emplace_back(0.5, 0.5, 0.0);  // on a face
  points.emplace_back(0.3, 0.6, 0.2);  // inside
  points.emplace_back(1.0, 0.25, 1.0);
  Result<ConvexPolyhedron> cube = ConvexPolyhedron::hull(points);
  ASSERT_TRUE(cube.ok()) << cube.error().message;
  EXPECT_EQ(cube->vertices().size(), 8u);
  EXPECT_EQ(cube->faces().size(), 6u);
}

TEST(ConvexPolyhedron, NearDuplicatePointsAreMerged) {
  std::vector<Vec3> points = unit_cube_corners();
  points.push_back(points[3] + Vec3(1e-13, -1e-13, 0.0));
  Result<ConvexPolyhedron> cube = ConvexPolyhedron::hull(points);
  ASSERT_TRUE(cube.ok());
  EXPECT_EQ(cube->vertices().size(), 8u);
}

TEST(ConvexPolyhedron, TinyPolyhedronUsesRelativeTolerances) {
  std::vector<Vec3> points;
  for (const Vec3& p : unit_cube_corners())
    points.push_back(1e-9 * p);
  Result<ConvexPolyhedron> cube = ConvexPolyhedron::hull(points);
  ASSERT_TRUE(cube.ok()) << cube.error().message;
  EXPECT_EQ(cube->faces().size(), 6u);
  EXPECT_NEAR(cube->volume(), 1e-27, 1e-40);
}

TEST(ConvexPolyhedron, FewerThanFourPointsIsAnError) {
  const std::vector<Vec3> points{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  Result<ConvexPolyhedron> hull = ConvexPolyhedron::hull(points);
  ASSERT_FALSE(hull.ok());
  EXPECT_EQ(hull.error().code, ErrorCode::kDegenerate);
  EXPECT_NE(hull.error().message.find("at least 4"), std::string::npos);
}

TEST(ConvexPolyhedron, DuplicatePointsLeavingThreeIsAnError) {
  const std::vector<Vec3> points{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 0, 0}, {0, 0, 0}};
  Result<ConvexPolyhedron> hull = ConvexPolyhedron::hull(points);
  ASSERT_FALSE(hull.ok());
  EXPECT_NE(hull.error().message.find("distinct"), std::string::npos) << hull.error().message;
}

TEST(ConvexPolyhedron, CoplanarPointsAreAnError) {
  std::vector<Vec3> points;
  for (int i = 0; i < 5; ++i) {
    for (int j = 0; j < 5; ++j)
      points.emplace_back(i, j, 0.5 * i - 0.25 * j);
  }
  Result<ConvexPolyhedron> hull = ConvexPolyhedron::hull(points);
  ASSERT_FALSE(hull.ok());
  EXPECT_NE(hull.error().message.find("coplanar"), std::string::npos) << hull.error().message;
}

TEST(ConvexPolyhedron, CollinearPointsAreAnError) {
  const std::vector<Vec3> points{{0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {3, 3, 3}, {-1, -1, -1}};
  Result<ConvexPolyhedron> hull = ConvexPolyhedron::hull(points);
  ASSERT_FALSE(hull.ok());
  EXPECT_NE(hull.error().message.find("collinear"), std::string::npos) << hull.error().message;
}

TEST(ConvexPolyhedron, NonFiniteCoordinatesAreAnInvalidArgument) {
  std::vector<Vec3> points = unit_cube_corners();
  points[2].y() = std::numeric_limits<double>::quiet_NaN();
  Result<ConvexPolyhedron> hull = ConvexPolyhedron::hull(points);
  ASSERT_FALSE(hull.ok());
  EXPECT_EQ(hull.error().code, ErrorCode::kInvalidArgument);
}

TEST(ConvexPolyhedron, BoxRejectsNonPositiveEdges) {
  EXPECT_FALSE(ConvexPolyhedron::box(1.0, 0.0, 1.0).ok());
  EXPECT_FALSE(ConvexPolyhedron::box(-1.0, 1.0, 1.0).ok());
  EXPECT_TRUE(ConvexPolyhedron::box(1.0, 2.0, 3.0).ok());
}

TEST(ConvexPolyhedron, RigidTransformKeepsVolumeAndValidity) {
  Result<ConvexPolyhedron> box = ConvexPolyhedron::box(1.0, 2.0, 3.0);
  ASSERT_TRUE(box.ok());
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
  transform.rotate(Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()));
  transform.pretranslate(Vec3(5, -2, 1));
  const ConvexPolyhedron moved = box->transformed(transform);
  EXPECT_NEAR(moved.volume(), 6.0, 1e-12);
  EXPECT_TRUE(moved.validate().ok());
  const Vec3 direction(0.3, -0.2, 0.9);
  EXPECT_NEAR(direction.dot(moved.vertices()[moved.support_vertex(direction)]),
              direction.dot(
                  transform *
                  box->vertices()[box->support_vertex(transform.linear().transpose() * direction)]),
              1e-12);
}

}  // namespace
}  // namespace crush::geometry
