#include "crush/geometry/grain_generator.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

namespace crush::geometry {
namespace {

TEST(GrainGenerator, SameSeedGivesBitwiseIdenticalGrains) {
  Rng first(42);
  Rng second(42);
  Result<ConvexPolyhedron> a = random_ellipsoid_grain({1.0, 0.9, 0.85, 20}, first);
  Result<ConvexPolyhedron> b = random_ellipsoid_grain({1.0, 0.9, 0.85, 20}, second);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->vertices().size(), b->vertices().size());
  for (std::size_t i = 0; i < a->vertices().size(); ++i) {
    EXPECT_EQ(a->vertices()[i], b->vertices()[i]);
  }
  EXPECT_EQ(a->faces(), b->faces());
  Rng other(43);
  Result<ConvexPolyhedron> c = random_ellipsoid_grain({1.0, 0.9, 0.85, 20}, other);
  ASSERT_TRUE(c.ok());
  EXPECT_NE(a->vertices()[0], c->vertices()[0]);
}

TEST(GrainGenerator, AllPointsOfAStrictlyConvexSurfaceAreHullVertices) {
  Rng rng(3);
  for (int trial = 0; trial < 50; ++trial) {
    Result<ConvexPolyhedron> grain = random_ellipsoid_grain({1.0, 0.9, 0.85, 20}, rng);
    ASSERT_TRUE(grain.ok()) << grain.error().message;
    EXPECT_EQ(grain->vertices().size(), 20u);
    EXPECT_TRUE(grain->validate().ok());
    for (const Vec3& v : grain->vertices()) {
      const double level =
          std::pow(v.x() / 1.0, 2) + std::pow(v.y() / 0.9, 2) + std::pow(v.z() / 0.85, 2);
      EXPECT_NEAR(level, 1.0, 1e-12);
    }
  }
}

// Area of the prolate spheroid x^2/a^2 + (y^2 + z^2)/b^2 = 1 between x0 and x1 (Simpson's rule on
// dA/dx = 2 pi sqrt(r^2 + (r r')^2), r(x) = b sqrt(1 - x^2/a^2)).
double spheroid_band_area(double a, double b, double x0, double x1) {
  const int n = 2000;
  const double h = (x1 - x0) / n;
  auto density = [&](double x) {
    const double r2 = b * b * (1.0 - x * x / (a * a));
    const double rr = b * b * x / (a * a);
    return 2.0 * std::numbers::pi * std::sqrt(std::max(r2, 0.0) + rr * rr);
  };
  double sum = density(x0) + density(x1);
  for (int i = 1; i < n; ++i)
    sum += density(x0 + i * h) * (i % 2 == 1 ? 4.0 : 2.0);
  return sum * h / 3.0;
}

TEST(GrainGenerator, SurfacePointsAreUniformOverArea) {
  // A needle-like spheroid: sampling the parameter sphere uniformly would put 50% of the points
  // at |x| < a/2; uniform over area puts the band's area fraction there instead.
  const EllipsoidGrainSpec spec{3.0, 1.0, 1.0, 4};
  const double expected = spheroid_band_area(spec.a, spec.b, -spec.a / 2, spec.a / 2) /
                          spheroid_band_area(spec.a, spec.b, -spec.a, spec.a);
  Rng rng(99);
  const int samples = 200000;
  int inside = 0;
  for (int i = 0; i < samples; ++i) {
    if (std::abs(sample_ellipsoid_surface(spec, rng).x()) < spec.a / 2)
      ++inside;
  }
  const double fraction = static_cast<double>(inside) / samples;
  const double sigma = std::sqrt(expected * (1 - expected) / samples);
  EXPECT_NEAR(fraction, expected, 4.0 * sigma);
  EXPECT_GT(std::abs(expected - 0.5), 20.0 * sigma);  // the test can tell the two apart
}

TEST(GrainGenerator, InvalidSpecsNameTheField) {
  Rng rng(1);
  struct Case {
    EllipsoidGrainSpec spec;
    const char* field;
  };
  const Case cases[] = {{{-1.0, 0.5, 0.5, 20}, "a:"},
                        {{1.0, 1.5, 0.5, 20}, "b:"},
                        {{1.0, 0.5, 0.7, 20}, "c:"},
                        {{1.0, 0.5, 0.5, 3}, "vertex_count:"},
                        {{NAN, 0.5, 0.5, 20}, "a:"}};
  for (const Case& c : cases) {
    Result<ConvexPolyhedron> grain = random_ellipsoid_grain(c.spec, rng);
    ASSERT_FALSE(grain.ok());
    EXPECT_EQ(grain.error().code, ErrorCode::kInvalidArgument);
    EXPECT_EQ(grain.error().message.rfind(c.field, 0), 0u) << grain.error().message;
  }
}

TEST(GrainGenerator, RandomRotationsAreUnitAndSpreadOverSO3) {
  Rng rng(8);
  Vec3 mean_axis = Vec3::Zero();
  const int samples = 20000;
  for (int i = 0; i < samples; ++i) {
    const Eigen::Quaterniond q = random_rotation(rng);
    EXPECT_NEAR(q.norm(), 1.0, 1e-14);
    mean_axis += q * Vec3::UnitZ();
  }
  // The rotated z axis is uniform on the sphere: its mean vanishes (sigma ~ 1/sqrt(3 N)).
  EXPECT_LT((mean_axis / samples).norm(), 5.0 / std::sqrt(3.0 * samples));
}

}  // namespace
}  // namespace crush::geometry
