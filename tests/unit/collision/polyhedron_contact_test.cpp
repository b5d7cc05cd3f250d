#include "crush/collision/polyhedron_contact.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "crush/geometry/grain_generator.h"

namespace crush::collision {
namespace {

using geometry::ConvexPolyhedron;

constexpr double kPi = std::numbers::pi;

PosedPolyhedron posed(const ConvexPolyhedron& shape, const Eigen::Isometry3d& pose) {
  PosedPolyhedron result;
  result.update(shape, pose);
  return result;
}

Eigen::Isometry3d pose_at(const Vec3& translation,
                          const Eigen::Quaterniond& rotation = Eigen::Quaterniond::Identity()) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = rotation.toRotationMatrix();
  pose.translation() = translation;
  return pose;
}

Eigen::Quaterniond about(const Vec3& axis, double angle) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis.normalized()));
}

// True when some point of `points` is within `tolerance` of `expected`.
bool contains_point(std::span<const ContactPoint> points, const Vec3& expected, double tolerance) {
  return std::any_of(points.begin(), points.end(), [&](const ContactPoint& p) {
    return (p.point - expected).norm() <= tolerance;
  });
}

double polygon_area(std::vector<Vec3> points, const Vec3& normal) {
  // Sort by angle around the centroid in the plane, then the shoelace formula.
  Vec3 centroid = Vec3::Zero();
  for (const Vec3& p : points)
    centroid += p;
  centroid /= static_cast<double>(points.size());
  const Vec3 u = normal.unitOrthogonal();
  const Vec3 v = normal.cross(u);
  std::sort(points.begin(), points.end(), [&](const Vec3& p, const Vec3& q) {
    return std::atan2((p - centroid).dot(v), (p - centroid).dot(u)) <
           std::atan2((q - centroid).dot(v), (q - centroid).dot(u));
  });
  double twice_area = 0.0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Vec3& p = points[i];
    const Vec3& q = points[(i + 1) % points.size()];
    twice_area += (p - centroid).cross(q - centroid).dot(normal);
  }
  return 0.5 * twice_area;
}

// Every case runs with unit cubes and with cubes scaled by 1e-4: tolerances must be relative.
class PolyhedronContact : public ::testing::TestWithParam<double> {
 protected:
  double s() const { return GetParam(); }
  double tolerance() const { return 1e-12 * s(); }
  const ConvexPolyhedron& cube() const { return cube_; }
  PosedPolyhedron cube_at(const Vec3& unit_translation,
                          const Eigen::Quaterniond& rotation = Eigen::Quaterniond::Identity()) {
    return posed(cube_, pose_at(s() * unit_translation, rotation));
  }

 private:
  ConvexPolyhedron cube_ = ConvexPolyhedron::box(GetParam(), GetParam(), GetParam()).value();
};

TEST_P(PolyhedronContact, AlignedCubesFaceToFaceGiveFourPointsAtTheSquareCorners) {
  const PosedPolyhedron lower = cube_at(Vec3::Zero());
  const PosedPolyhedron upper = cube_at(Vec3(0.0, 0.0, 1.01));
  const auto manifold = collide_polyhedra(lower, upper, {});
  ASSERT_TRUE(manifold.has_value());
  EXPECT_NEAR((manifold->normal - Vec3::UnitZ()).norm(), 0.0, 1e-12);
  ASSERT_EQ(manifold->point_count, 4);
  for (const ContactPoint& point : manifold->active_points())
    EXPECT_NEAR(point.gap, 0.01 * s(), tolerance());
  for (double x : {-0.5, 0.5}) {
    for (double y : {-0.5, 0.5})
      EXPECT_TRUE(contains_point(manifold->active_points(), s() * Vec3(x, y, 0.505), tolerance()));
  }
}

TEST_P(PolyhedronContact, ShiftedCubesGiveTheOverlapRectangleCorners) {
  const PosedPolyhedron lower = cube_at(Vec3::Zero());
  const PosedPolyhedron upper = cube_at(Vec3(0.5, 0.0, 1.01));
  const auto manifold = collide_polyhedra(lower, upper, {});
  ASSERT_TRUE(manifold.has_value());
  ASSERT_EQ(manifold->point_count, 4);
  for (const ContactPoint& point : manifold->active_points())
    EXPECT_NEAR(point.gap, 0.01 * s(), tolerance());
  for (double x : {0.0, 0.5}) {
    for (double y : {-0.5, 0.5})
      EXPECT_TRUE(contains_point(manifold->active_points(), s() * Vec3(x, y, 0.505), tolerance()));
  }
}

TEST_P(PolyhedronContact, CubeOnRotatedCubeKeepsFourPointsSpanningMostOfTheOctagon) {
  const PosedPolyhedron lower = cube_at(Vec3::Zero());
  const PosedPolyhedron upper = cube_at(Vec3(0.0, 0.0, 1.01), about(Vec3::UnitZ(), kPi / 4));
  const auto manifold = collide_polyhedra(lower, upper, {});
  ASSERT_TRUE(manifold.has_value());
  EXPECT_NEAR((manifold->normal - Vec3::UnitZ()).norm(), 0.0, 1e-12);
  ASSERT_EQ(manifold->point_count, 4);
  std::vector<Vec3> points;
  const double half_diagonal = std::sqrt(0.5);
  for (const ContactPoint& point : manifold->active_points()) {
    EXPECT_NEAR(point.gap, 0.01 * s(), tolerance());
    const Vec3 p = point.point / s();
    EXPECT_NEAR(p.z(), 0.505, 1e-12);
    // Inside both squares: |x|, |y| <= 1/2 and |x| + |y| <= 1/sqrt(2).
    EXPECT_LE(std::abs(p.x()), 0.5 + 1e-12);
    EXPECT_LE(std::abs(p.y()), 0.5 + 1e-12);
    EXPECT_LE(std::abs(p.x()) + std::abs(p.y()), half_diagonal + 1e-12);
    points.push_back(p);
  }
  // The regular octagon has area 2 (sqrt 2 - 1) = 0.828; the best inscribed quadrilateral on its
  // vertices covers 1/sqrt(2) of it.
  const double octagon_area = 2.0 * (std::sqrt(2.0) - 1.0);
  EXPECT_GE(polygon_area(points, Vec3::UnitZ()), 0.7 * octagon_area);
}

TEST_P(PolyhedronContact, VertexPointingDownGivesOnePointAtTheVertex) {
  const Eigen::Quaterniond rotation =
      Eigen::Quaterniond::FromTwoVectors(Vec3(-1.0, -1.0, -1.0).normalized(), -Vec3::UnitZ());
  const double height = 0.02;
  const double half_diagonal = std::sqrt(3.0) / 2.0;
  const PosedPolyhedron lower = cube_at(Vec3::Zero());
  const PosedPolyhedron upper = cube_at(Vec3(0.1, -0.2, 0.5 + height + half_diagonal), rotation);
  const auto manifold = collide_polyhedra(lower, upper, {});
  ASSERT_TRUE(manifold.has_value());
  EXPECT_NEAR((manifold->normal - Vec3::UnitZ()).norm(), 0.0, 1e-12);
  ASSERT_EQ(manifold->point_count, 1);
  EXPECT_NEAR(manifold->points[0].gap, height * s(), 1e-11 * s());
  EXPECT_NEAR((manifold->points[0].point - s() * Vec3(0.1, -0.2, 0.5 + height / 2)).norm(), 0.0,
              1e-11 * s());
}

TEST_P(PolyhedronContact, EdgeLyingOnAFaceGivesTwoPointsAtItsClippedEnds) {
  const double height = 0.01;
  const double half_diagonal = std::sqrt(0.5);
  const PosedPolyhedron lower = cube_at(Vec3::Zero());
  // The lowest edge runs along x from x = -0.2 to 0.8; the face ends at x = 0.5.
  const PosedPolyhedron upper =
      cube_at(Vec3(0.3, 0.1, 0.5 + height + half_diagonal), about(Vec3::UnitX(), kPi / 4));
  const auto manifold = collide_polyhedra(lower, upper, {});
  ASSERT_TRUE(manifold.has_value());
  EXPECT_NEAR((manifold->normal - Vec3::UnitZ()).norm(), 0.0, 1e-12);
  ASSERT_EQ(manifold->point_count, 2);
  const double z = 0.5 + height / 2;
  EXPECT_TRUE(contains_point(manifold->active_points(), s() * Vec3(-0.2, 0.1, z), 1e-11 * s()));
  EXPECT_TRUE(contains_point(manifold->active_points(), s() * Vec3(0.5, 0.1, z), 1e-11 * s()));
  for (const ContactPoint& point : manifold->active_points())
    EXPECT_NEAR(point.gap, height * s(), 1e-11 * s());
}

TEST_P(PolyhedronContact, CrossingEdgesGiveOnePointBetweenTheClosestPoints) {
  const double height = 0.01;
  const double half_diagonal = std::sqrt(0.5);
  // Lower cube: top edge along x at z = 1/sqrt 2. Upper cube: bottom edge along y.
  const PosedPolyhedron lower = cube_at(Vec3::Zero(), about(Vec3::UnitX(), kPi / 4));
  const PosedPolyhedron upper =
      cube_at(Vec3(0.1, 0.2, 2.0 * half_diagonal + height), about(Vec3::UnitY(), kPi / 4));
  const auto manifold = collide_polyhedra(lower, upper, {});
  ASSERT_TRUE(manifold.has_value());
  EXPECT_NEAR((manifold->normal - Vec3::UnitZ()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(manifold->normal.dot(Vec3::UnitX()), 0.0, 1e-12);
  EXPECT_NEAR(manifold->normal.dot(Vec3::UnitY()), 0.0, 1e-12);
  ASSERT_EQ(manifold->point_count, 1);
  EXPECT_EQ(reference_kind(manifold->points[0].feature_id), ReferenceKind::kEdgePair);
  EXPECT_NEAR(manifold->points[0].gap, height * s(), 1e-11 * s());
  EXPECT_NEAR((manifold->points[0].point - s() * Vec3(0.1, 0.0, half_diagonal + height / 2)).norm(),
              0.0, 1e-11 * s());
}

TEST_P(PolyhedronContact, GapBeyondTheAlertDistanceGivesNoContact) {
  // Alert distance: 0.05 * sqrt(3) / 2 = 0.0433 of the edge length.
  const PosedPolyhedron lower = cube_at(Vec3::Zero());
  EXPECT_FALSE(collide_polyhedra(lower, cube_at(Vec3(0.0, 0.0, 1.045)), {}).has_value());
  EXPECT_TRUE(collide_polyhedra(lower, cube_at(Vec3(0.0, 0.0, 1.042)), {}).has_value());
  EXPECT_FALSE(collide_polyhedra(lower, cube_at(Vec3(3.0, 0.0, 0.0)), {}).has_value());
  const Vec3 up = Vec3::UnitZ();
  EXPECT_FALSE(collide_polyhedra(lower, cube_at(Vec3(0.3, 0.0, 1.045)), {}, &up).has_value());
}

TEST_P(PolyhedronContact, OverlapGivesNegativeGapsEqualToTheDepth) {
  const PosedPolyhedron lower = cube_at(Vec3::Zero());
  const PosedPolyhedron upper = cube_at(Vec3(0.2, 0.1, 1.0 - 0.003));
  const auto manifold = collide_polyhedra(lower, upper, {});
  ASSERT_TRUE(manifold.has_value());
  EXPECT_NEAR((manifold->normal - Vec3::UnitZ()).norm(), 0.0, 1e-12);
  ASSERT_EQ(manifold->point_count, 4);
  for (const ContactPoint& point : manifold->active_points())
    EXPECT_NEAR(point.gap, -0.003 * s(), tolerance());
}

void expect_same_contact_with_flipped_normal(const PosedPolyhedron& a, const PosedPolyhedron& b,
                                             double tolerance) {
  const auto forward = collide_polyhedra(a, b, {});
  const auto backward = collide_polyhedra(b, a, {});
  ASSERT_TRUE(forward.has_value() && backward.has_value());
  EXPECT_NEAR((forward->normal + backward->normal).norm(), 0.0, 1e-12);
  ASSERT_EQ(forward->point_count, backward->point_count);
  for (const ContactPoint& point : forward->active_points()) {
    const auto match = std::find_if(
        backward->active_points().begin(), backward->active_points().end(),
        [&](const ContactPoint& other) { return (other.point - point.point).norm() <= tolerance; });
    ASSERT_NE(match, backward->active_points().end());
    EXPECT_NEAR(match->gap, point.gap, tolerance);
  }
}

TEST_P(PolyhedronContact, SwappingTheBodiesFlipsTheNormalAndKeepsThePoints) {
  const double half_diagonal = std::sqrt(0.5);
  expect_same_contact_with_flipped_normal(cube_at(Vec3::Zero()), cube_at(Vec3(0.3, -0.2, 1.01)),
                                          1e-11 * s());
  const Eigen::Quaterniond vertex_down =
      Eigen::Quaterniond::FromTwoVectors(Vec3(-1.0, -1.0, -1.0).normalized(), -Vec3::UnitZ());
  expect_same_contact_with_flipped_normal(
      cube_at(Vec3::Zero()), cube_at(Vec3(0.1, 0.0, 0.52 + std::sqrt(3.0) / 2), vertex_down),
      1e-11 * s());
  expect_same_contact_with_flipped_normal(
      cube_at(Vec3::Zero(), about(Vec3::UnitX(), kPi / 4)),
      cube_at(Vec3(0.1, 0.2, 2.0 * half_diagonal + 0.01), about(Vec3::UnitY(), kPi / 4)),
      1e-11 * s());
}

std::multiset<std::uint64_t> feature_ids(const ContactManifold& manifold) {
  std::multiset<std::uint64_t> ids;
  for (const ContactPoint& point : manifold.active_points())
    ids.insert(point.feature_id);
  return ids;
}

TEST_P(PolyhedronContact, FeatureIdsSurviveATinyRigidPerturbation) {
  const PosedPolyhedron lower = cube_at(Vec3::Zero());
  const std::vector<std::pair<Vec3, Eigen::Quaterniond>> resting = {
      {Vec3(0.3, 0.2, 1.001), Eigen::Quaterniond::Identity()},
      {Vec3(0.0, 0.0, 1.001), about(Vec3::UnitZ(), kPi / 4)},
      {Vec3(0.1, 0.3, 1.001), about(Vec3::UnitZ(), 0.3)},
  };
  const Eigen::Quaterniond nudge = about(Vec3(0.3, -0.5, 0.8), 1e-6);
  for (const auto& [position, rotation] : resting) {
    const auto before = collide_polyhedra(lower, cube_at(position, rotation), {});
    ASSERT_TRUE(before.has_value());
    const PosedPolyhedron nudged = cube_at(position + Vec3(2e-7, -1e-7, 3e-7), nudge * rotation);
    const auto after = collide_polyhedra(lower, nudged, {});
    ASSERT_TRUE(after.has_value());
    EXPECT_EQ(feature_ids(*before), feature_ids(*after));
    EXPECT_EQ(feature_ids(*before).size(), std::size_t(before->point_count));
    const auto warm = collide_polyhedra(lower, nudged, {}, &before->normal);
    ASSERT_TRUE(warm.has_value());
    EXPECT_EQ(feature_ids(*before), feature_ids(*warm));
  }
}

INSTANTIATE_TEST_SUITE_P(UnitAndTinyCubes, PolyhedronContact, ::testing::Values(1.0, 1e-4));

// Brute-force separating-axis test over every face normal and every edge-pair cross product,
// both orientations: the largest separation (a lower bound of the distance when separated, the
// least penetration when overlapping).
double brute_force_separation(const PosedPolyhedron& a, const PosedPolyhedron& b) {
  auto separation_along = [&](const Vec3& n) {
    double max_a = -INFINITY;
    double min_a = INFINITY;
    double max_b = -INFINITY;
    double min_b = INFINITY;
    for (const Vec3& v : a.vertices) {
      max_a = std::max(max_a, n.dot(v));
      min_a = std::min(min_a, n.dot(v));
    }
    for (const Vec3& v : b.vertices) {
      max_b = std::max(max_b, n.dot(v));
      min_b = std::min(min_b, n.dot(v));
    }
    return std::max(min_b - max_a, min_a - max_b);
  };
  double best = -INFINITY;
  for (const auto& plane : a.face_planes)
    best = std::max(best, separation_along(plane.normal));
  for (const auto& plane : b.face_planes)
    best = std::max(best, separation_along(plane.normal));
  for (const auto& edge_a : a.shape->edges()) {
    const Vec3 u = a.vertices[edge_a.to] - a.vertices[edge_a.from];
    for (const auto& edge_b : b.shape->edges()) {
      const Vec3 v = b.vertices[edge_b.to] - b.vertices[edge_b.from];
      const Vec3 axis = u.cross(v);
      if (axis.norm() > 1e-6 * u.norm() * v.norm())
        best = std::max(best, separation_along(axis.normalized()));
    }
  }
  return best;
}

bool inside(const PosedPolyhedron& body, const Vec3& x) {
  return std::all_of(body.face_planes.begin(), body.face_planes.end(),
                     [&](const geometry::Plane& plane) { return plane.signed_distance(x) < 0.0; });
}

TEST(PolyhedronContactRandomGrains, AgreesWithBruteForceSeparatingAxes) {
  Rng rng(2024);
  const NarrowPhaseSettings settings;
  int separated_contacts = 0;
  int overlapping_contacts = 0;
  int misses = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const double size = trial % 2 == 0 ? 1.0 : 1e-4;
    const auto shape_a =
        geometry::random_ellipsoid_grain({size, 0.8 * size, 0.6 * size, 20}, rng).value();
    const auto shape_b =
        geometry::random_ellipsoid_grain({size, 0.9 * size, 0.5 * size, 20}, rng).value();
    const PosedPolyhedron a = posed(shape_a, pose_at(Vec3::Zero(), geometry::random_rotation(rng)));
    // B's origin on a random ray from A's, at a distance that makes every kind of contact likely.
    const Vec3 direction = geometry::random_rotation(rng) * Vec3::UnitX();
    PosedPolyhedron b = posed(shape_b, pose_at(Vec3::Zero(), geometry::random_rotation(rng)));
    const double reach = a.bounding_radius + b.bounding_radius;
    b = posed(shape_b,
              pose_at(rng.uniform(0.3, 1.0) * reach * direction, geometry::random_rotation(rng)));

    const double alert = settings.alert_fraction * std::min(a.bounding_radius, b.bounding_radius);
    const double separation = brute_force_separation(a, b);
    const auto manifold = collide_polyhedra(a, b, settings);
    const double slack = 1e-9 * size;
    if (separation > alert + slack) {
      EXPECT_FALSE(manifold.has_value()) << "trial " << trial;
      continue;
    }
    if (separation < alert - slack && !manifold.has_value()) {
      ++misses;
      ADD_FAILURE() << "trial " << trial << ": separation " << separation << " < alert " << alert
                    << " but no contact";
      continue;
    }
    if (!manifold.has_value())
      continue;
    ASSERT_GE(manifold->point_count, 1);
    ASSERT_LE(manifold->point_count, 4);
    EXPECT_NEAR(manifold->normal.norm(), 1.0, 1e-12);
    double min_gap = INFINITY;
    for (const ContactPoint& point : manifold->active_points()) {
      min_gap = std::min(min_gap, point.gap);
      EXPECT_LE(point.gap, alert + slack);
    }
    // The chosen axis is (within the preference margin) the best separating axis, and every
    // point's gap is at least its separation.
    const double preference = 2e-3 * std::min(a.bounding_radius, b.bounding_radius);
    EXPECT_GE(min_gap, separation - preference - slack) << "trial " << trial;
    if (separation > 0.0) {
      ++separated_contacts;
      EXPECT_GT(min_gap, 0.0) << "trial " << trial;
      double closest_vertices = INFINITY;
      for (const Vec3& u : a.vertices) {
        for (const Vec3& v : b.vertices)
          closest_vertices = std::min(closest_vertices, (u - v).norm());
      }
      EXPECT_LE(min_gap, closest_vertices + slack) << "trial " << trial;
    }
    if (inside(a, b.center) || inside(b, a.center)) {
      ++overlapping_contacts;
      EXPECT_LT(min_gap, 0.0) << "trial " << trial;
    }
  }
  EXPECT_EQ(misses, 0);
  EXPECT_GT(separated_contacts, 50);
  EXPECT_GT(overlapping_contacts, 50);
}

}  // namespace
}  // namespace crush::collision
