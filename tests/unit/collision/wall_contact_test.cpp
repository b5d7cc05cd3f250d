#include "crush/collision/wall_contact.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "crush/common/random.h"
#include "crush/geometry/grain_generator.h"

namespace crush::collision {
namespace {

PosedPolyhedron posed(const geometry::ConvexPolyhedron& shape, const Eigen::Isometry3d& pose) {
  PosedPolyhedron result;
  result.update(shape, pose);
  return result;
}

Eigen::Isometry3d translation(double x, double y, double z) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Vec3(x, y, z);
  return pose;
}

TEST(PlaneContact, RestingBoxGivesFourCornerPointsWithTheGap) {
  const auto box = geometry::ConvexPolyhedron::box(2.0, 1.0, 1.0).value();
  const PosedPolyhedron body = posed(box, translation(0, 0, 0.5 + 1e-3));
  const auto manifold = collide_with_plane({Vec3::UnitZ(), 0.0}, body, 0.05);
  ASSERT_TRUE(manifold.has_value());
  EXPECT_EQ(manifold->point_count, 4);
  EXPECT_EQ(manifold->normal, Vec3::UnitZ());
  double area_x = 0.0, area_y = 0.0;
  for (const ContactPoint& p : manifold->active_points()) {
    EXPECT_NEAR(p.gap, 1e-3, 1e-14);
    EXPECT_NEAR(p.point.z(), 0.5e-3, 1e-14);
    area_x = std::max(area_x, std::abs(p.point.x()));
    area_y = std::max(area_y, std::abs(p.point.y()));
  }
  EXPECT_NEAR(area_x, 1.0, 1e-14);
  EXPECT_NEAR(area_y, 0.5, 1e-14);
}

// An octagonal prism lying flat: eight equally deep candidates, four kept. Tilting it by
// round-off (1e-12 rad, either way about either axis) must not change which four, or the
// solver loses their warm starts from one step to the next (point_reduction.h).
TEST(PlaneContact, AFlatPatchKeepsTheSameFourPointsUnderRoundOffTilts) {
  std::vector<Vec3> points;
  for (int k = 0; k < 8; ++k) {
    const double angle = k * M_PI / 4.0;
    for (const double z : {-0.25, 0.25})
      points.emplace_back(std::cos(angle), std::sin(angle), z);
  }
  const auto prism = geometry::ConvexPolyhedron::hull(points).value();
  std::vector<std::vector<std::uint64_t>> kept;
  for (const Vec3& axis : {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 0).normalized().eval()}) {
    for (const double tilt : {-1e-12, 0.0, 1e-12}) {
      Eigen::Isometry3d pose = translation(0, 0, 0.25 - 1e-4);
      pose.rotate(Eigen::AngleAxisd(tilt, axis));
      const auto manifold = collide_with_plane({Vec3::UnitZ(), 0.0}, posed(prism, pose), 0.05);
      ASSERT_TRUE(manifold.has_value());
      ASSERT_EQ(manifold->point_count, 4);
      std::vector<std::uint64_t> ids;
      for (const ContactPoint& p : manifold->active_points())
        ids.push_back(p.feature_id);
      std::sort(ids.begin(), ids.end());
      kept.push_back(ids);
    }
  }
  for (const auto& ids : kept)
    EXPECT_EQ(ids, kept.front());
}

TEST(PlaneContact, BeyondTheAlertDistanceThereIsNoContact) {
  const auto box = geometry::ConvexPolyhedron::box(1.0, 1.0, 1.0).value();
  EXPECT_FALSE(collide_with_plane({Vec3::UnitZ(), 0.0}, posed(box, translation(0, 0, 0.6)), 0.05));
  // A downward-facing top plate at z = 2 sees the box from above.
  const auto top =
      collide_with_plane({-Vec3::UnitZ(), -2.0}, posed(box, translation(0, 0, 1.49)), 0.05);
  ASSERT_TRUE(top.has_value());
  EXPECT_NEAR(top->points[0].gap, 0.01, 1e-14);
}

TEST(PlaneContact, TiltedBoxTouchesWithItsLowestVertexAndOverlapIsNegative) {
  const auto box = geometry::ConvexPolyhedron::box(1.0, 1.0, 1.0).value();
  Eigen::Isometry3d pose = translation(0, 0, 0.5);
  pose.rotate(Eigen::AngleAxisd(0.3, Vec3::UnitX()));
  pose.rotate(Eigen::AngleAxisd(0.4, Vec3::UnitY()));
  const PosedPolyhedron body = posed(box, pose);
  double lowest = INFINITY;
  for (const Vec3& v : body.vertices)
    lowest = std::min(lowest, v.z());
  const auto manifold = collide_with_plane({Vec3::UnitZ(), 0.0}, body, 0.01);
  ASSERT_TRUE(manifold.has_value());
  EXPECT_EQ(manifold->point_count, 1);
  EXPECT_NEAR(manifold->points[0].gap, lowest, 1e-14);
  EXPECT_LT(lowest, 0.0);
}

TEST(PlaneContact, ManyCoplanarVerticesAreReducedToTheFourSpanningTheLargestArea) {
  // An octagonal prism standing on the plane: 8 bottom vertices, keep 4 spanning >= a square.
  std::vector<Vec3> points;
  for (int k = 0; k < 8; ++k) {
    const double angle = k * M_PI / 4.0;
    points.emplace_back(std::cos(angle), std::sin(angle), 0.0);
    points.emplace_back(std::cos(angle), std::sin(angle), 1.0);
  }
  const auto prism = geometry::ConvexPolyhedron::hull(points).value();
  const auto manifold =
      collide_with_plane({Vec3::UnitZ(), 0.0}, posed(prism, translation(0, 0, 0)), 0.01);
  ASSERT_TRUE(manifold.has_value());
  ASSERT_EQ(manifold->point_count, 4);
  std::vector<Vec3> kept;
  for (const auto& p : manifold->active_points())
    kept.push_back(p.point);
  // The four kept points span at least the inscribed square's area (2).
  const double area = 0.5 * std::abs((kept[1] - kept[0]).cross(kept[2] - kept[0]).z()) +
                      0.5 * std::abs((kept[2] - kept[0]).cross(kept[3] - kept[0]).z());
  EXPECT_GT(area, 1.9);
}

TEST(CylinderContact, VerticesNearTheWallGetRadialInwardNormals) {
  const CylinderWall wall{0.0, 0.0, 2.0};
  const auto box = geometry::ConvexPolyhedron::box(1.0, 1.0, 1.0).value();
  std::vector<ContactManifold> out;
  // Centred on the axis the box is far from the wall; at x = 1.42 the four vertices of its +x
  // face sit at radius hypot(1.92, 0.5) = 1.984, a gap of 0.016 inside the alert distance.
  EXPECT_EQ(collide_with_cylinder(wall, posed(box, translation(0.0, 0.0, 0.0)), 0.05, out), 0);
  const int n = collide_with_cylinder(wall, posed(box, translation(1.42, 0.0, 0.0)), 0.05, out);
  ASSERT_EQ(n, 4);
  for (const ContactManifold& m : out) {
    const Vec3& p = m.points[0].point;
    const double r = std::hypot(p.x(), p.y());
    // The point sits midway between the vertex and the wall; gap = R - r_vertex.
    const double vertex_r = r - 0.5 * m.points[0].gap;
    EXPECT_NEAR(m.points[0].gap, 2.0 - vertex_r, 1e-12);
    EXPECT_NEAR(m.normal.z(), 0.0, 1e-15);
    EXPECT_NEAR(m.normal.dot(Vec3(p.x(), p.y(), 0).normalized()), -1.0, 1e-12);
  }
}

TEST(CylinderContact, RandomGrainGapsMatchTheRadialDistanceOfEveryVertex) {
  Rng rng(4);
  const auto grain = geometry::random_ellipsoid_grain({0.1, 0.09, 0.085, 20}, rng).value();
  const CylinderWall wall{0.2, -0.1, 1.0};
  for (int trial = 0; trial < 200; ++trial) {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = geometry::random_rotation(rng).toRotationMatrix();
    const double angle = rng.uniform(0.0, 2.0 * M_PI);
    const double radius = rng.uniform(0.7, 1.0);
    pose.translation() = Vec3(0.2 + radius * std::cos(angle), -0.1 + radius * std::sin(angle), 0.3);
    const PosedPolyhedron body = posed(grain, pose);
    double min_gap = INFINITY;
    for (const Vec3& v : body.vertices) {
      min_gap = std::min(min_gap, 1.0 - std::hypot(v.x() - 0.2, v.y() + 0.1));
    }
    std::vector<ContactManifold> out;
    collide_with_cylinder(wall, body, 0.01, out);
    if (min_gap < 0.01) {
      ASSERT_FALSE(out.empty());
      EXPECT_NEAR(out.front().points[0].gap, min_gap, 1e-14);  // deepest first
    } else {
      EXPECT_TRUE(out.empty());
    }
  }
}

}  // namespace
}  // namespace crush::collision
