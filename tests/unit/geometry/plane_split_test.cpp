#include "crush/geometry/plane_split.h"

#include <cmath>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "crush/geometry/grain_generator.h"
#include "crush/geometry/mass_properties.h"

namespace crush::geometry {
namespace {

Vec3 random_unit_vector(Rng& rng) {
  return random_rotation(rng) * Vec3::UnitZ();
}

TEST(PlaneSplit, CubeAlongADiagonalPlaneGivesTwoPrisms) {
  Result<ConvexPolyhedron> cube = ConvexPolyhedron::box(1.0, 1.0, 1.0);
  ASSERT_TRUE(cube.ok());
  const Plane plane = Plane::through(Vec3::Zero(), Vec3(1.0, -1.0, 0.0));
  Result<SplitResult> parts = split(*cube, plane);
  ASSERT_TRUE(parts.ok()) << parts.error().message;
  EXPECT_TRUE(parts->behind.validate().ok());
  EXPECT_TRUE(parts->front.validate().ok());
  EXPECT_EQ(parts->behind.faces().size(), 5u);  // triangular prism
  const double total = parts->behind.volume() + parts->front.volume();
  EXPECT_NEAR(total / cube->volume(), 1.0, 1e-12);
  EXPECT_NEAR(parts->behind.volume(), 0.5, 1e-12);
  EXPECT_NEAR(parts->cut_area, std::numbers::sqrt2, 1e-12);  // a 1 x sqrt(2) rectangle
  EXPECT_EQ(parts->cut_polygon.size(), 4u);
}

TEST(PlaneSplit, CubeAcrossItsBodyDiagonalGivesARegularHexagon) {
  Result<ConvexPolyhedron> cube = ConvexPolyhedron::box(1.0, 1.0, 1.0);
  ASSERT_TRUE(cube.ok());
  Result<SplitResult> parts = split(*cube, Plane::through(Vec3::Zero(), Vec3(1.0, 1.0, 1.0)));
  ASSERT_TRUE(parts.ok()) << parts.error().message;
  EXPECT_EQ(parts->cut_polygon.size(), 6u);
  // Side sqrt(2)/2: area 3 sqrt(3)/2 s^2 = 3 sqrt(3) / 4.
  EXPECT_NEAR(parts->cut_area, 3.0 * std::sqrt(3.0) / 4.0, 1e-12);
  EXPECT_NEAR((parts->behind.volume() + parts->front.volume()) / cube->volume(), 1.0, 1e-12);
  EXPECT_NEAR(parts->behind.volume(), 0.5, 1e-12);
  // The cut polygon runs counter-clockwise about the plane normal.
  const auto& polygon = parts->cut_polygon;
  const Vec3 turn = (polygon[1] - polygon[0]).cross(polygon[2] - polygon[1]);
  EXPECT_GT(turn.dot(Vec3(1.0, 1.0, 1.0)), 0.0);
}

TEST(PlaneSplit, OffCentreCutOfABoxMatchesClosedForms) {
  Result<ConvexPolyhedron> box = ConvexPolyhedron::box(2.0, 1.0, 0.5);
  ASSERT_TRUE(box.ok());
  Result<SplitResult> parts = split(*box, Plane::through(Vec3(0.3, 0, 0), Vec3::UnitX()));
  ASSERT_TRUE(parts.ok());
  EXPECT_NEAR(parts->behind.volume(), 1.3 * 1.0 * 0.5, 1e-12);
  EXPECT_NEAR(parts->front.volume(), 0.7 * 1.0 * 0.5, 1e-12);
  EXPECT_NEAR(parts->cut_area, 0.5, 1e-12);
  EXPECT_GT(parts->front.face_planes()[0].normal.norm(), 0.0);
}

TEST(PlaneSplit, ACutThroughVerticesSnapsThemOntoThePlane) {
  Result<ConvexPolyhedron> cube = ConvexPolyhedron::box(1.0, 1.0, 1.0);
  ASSERT_TRUE(cube.ok());
  // The plane x = y passes through four vertices and two edges of the cube exactly.
  Result<SplitResult> parts = split(*cube, Plane::through(Vec3::Zero(), Vec3(1.0, -1.0, 0.0)));
  ASSERT_TRUE(parts.ok());
  EXPECT_EQ(parts->behind.vertices().size(), 6u);
  EXPECT_EQ(parts->front.vertices().size(), 6u);
}

TEST(PlaneSplit, APlaneMissingThePolyhedronIsAnError) {
  Result<ConvexPolyhedron> cube = ConvexPolyhedron::box(1.0, 1.0, 1.0);
  ASSERT_TRUE(cube.ok());
  Result<SplitResult> parts = split(*cube, Plane::through(Vec3(0, 0, 2), Vec3::UnitZ()));
  ASSERT_FALSE(parts.ok());
  EXPECT_EQ(parts.error().code, ErrorCode::kDegenerate);
  EXPECT_NE(parts.error().message.find("misses"), std::string::npos);
  // Touching a face is no split either.
  EXPECT_FALSE(split(*cube, Plane::through(Vec3(0, 0, 0.5), Vec3::UnitZ())).ok());
  // Nor is a plane through a single vertex.
  EXPECT_FALSE(split(*cube, Plane::through(Vec3(0.5, 0.5, 0.5), Vec3(1, 1, 1))).ok());
}

TEST(PlaneSplit, ASliverChildIsRefusedWithItsReason) {
  Result<ConvexPolyhedron> cube = ConvexPolyhedron::box(1.0, 1.0, 1.0);
  ASSERT_TRUE(cube.ok());
  // Cuts off a corner tetrahedron of volume ~1e-15 of the cube.
  const Vec3 normal = Vec3(1, 1, 1).normalized();
  const Plane plane{normal, normal.dot(Vec3(0.5, 0.5, 0.5)) - 1e-5};
  Result<SplitResult> parts = split(*cube, plane);
  ASSERT_FALSE(parts.ok());
  EXPECT_NE(parts.error().message.find("volume fraction"), std::string::npos)
      << parts.error().message;
}

TEST(PlaneSplit, AnInvalidPlaneNormalIsAnInvalidArgument) {
  Result<ConvexPolyhedron> cube = ConvexPolyhedron::box(1.0, 1.0, 1.0);
  ASSERT_TRUE(cube.ok());
  Result<SplitResult> parts = split(*cube, Plane{Vec3(0, 0, 2), 0.0});
  ASSERT_FALSE(parts.ok());
  EXPECT_EQ(parts.error().code, ErrorCode::kInvalidArgument);
}

// Gruenbaum (1960): a hyperplane through the centroid of a convex body in R^3 leaves at least
// (3/4)^3 = 27/64 of the volume on each side.
TEST(PlaneSplit, PlanesThroughTheCentroidLeaveEachSideBetween27And37Of64) {
  Rng rng(11);
  for (int grain_index = 0; grain_index < 20; ++grain_index) {
    Result<ConvexPolyhedron> grain = random_ellipsoid_grain({1.0, 0.9, 0.85, 20}, rng);
    ASSERT_TRUE(grain.ok());
    const MassProperties mass = mass_properties(*grain);
    for (int trial = 0; trial < 50; ++trial) {
      Result<SplitResult> parts =
          split(*grain, Plane::through(mass.centroid, random_unit_vector(rng)));
      ASSERT_TRUE(parts.ok()) << parts.error().message;
      const double fraction = parts->behind.volume() / mass.volume;
      EXPECT_GE(fraction, 27.0 / 64.0);
      EXPECT_LE(fraction, 37.0 / 64.0);
      EXPECT_NEAR((parts->behind.volume() + parts->front.volume()) / mass.volume, 1.0, 1e-12);
    }
  }
}

TEST(PlaneSplit, TwelveGenerationsOfCentroidSplitsStayValid) {
  Rng rng(5);
  Result<ConvexPolyhedron> grain = random_ellipsoid_grain({1.0, 0.9, 0.85, 20}, rng);
  ASSERT_TRUE(grain.ok());
  const double initial_volume = grain->volume();
  std::vector<ConvexPolyhedron> pieces{*grain};
  double cut_area = 0.0;
  for (int generation = 1; generation <= 12; ++generation) {
    std::vector<ConvexPolyhedron> next;
    for (const ConvexPolyhedron& piece : pieces) {
      const MassProperties mass = mass_properties(piece);
      Result<SplitResult> parts =
          split(piece, Plane::through(mass.centroid, random_unit_vector(rng)));
      ASSERT_TRUE(parts.ok()) << "generation " << generation << ": " << parts.error().message;
      for (const ConvexPolyhedron* child : {&parts->behind, &parts->front}) {
        const Status valid = child->validate();
        ASSERT_TRUE(valid.ok()) << "generation " << generation << ": " << valid.error().message;
        next.push_back(*child);
      }
      cut_area += parts->cut_area;
    }
    pieces = std::move(next);
  }
  ASSERT_EQ(pieces.size(), 4096u);
  double volume = 0.0;
  for (const ConvexPolyhedron& piece : pieces)
    volume += piece.volume();
  EXPECT_NEAR(volume / initial_volume, 1.0, 1e-10);
  EXPECT_GT(cut_area, 0.0);
}

}  // namespace
}  // namespace crush::geometry
