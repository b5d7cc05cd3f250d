#include "crush/dynamics/nsgs.h"

#include <cmath>

#include <gtest/gtest.h>

#include "crush/common/random.h"

namespace crush::dynamics {
namespace {

// Checks the Signorini-Coulomb conditions for u = q + W r: r in the cone, u_n >= 0, r_n u_n = 0,
// and either sticking (u_t = 0) or sliding at the cone boundary opposite to u_t.
void expect_coulomb_solution(const Mat3& W, const Vec3& q, double mu, const Vec3& r) {
  const Vec3 u = q + W * r;
  const double scale = q.norm() + (W * r).norm();
  const double rt = std::hypot(r.y(), r.z());
  const double ut = std::hypot(u.y(), u.z());
  EXPECT_GE(r.x(), -1e-12 * r.norm());
  EXPECT_LE(rt, mu * r.x() * (1 + 1e-9) + 1e-14);
  EXPECT_GE(u.x(), -1e-9 * scale);
  EXPECT_LT(std::abs(r.x() * u.x()), 1e-9 * scale * (r.norm() + 1e-300));
  if (r.x() > 0.0 && ut > 1e-9 * scale) {  // sliding: on the boundary, opposite to the slip
    EXPECT_NEAR(rt, mu * r.x(), 1e-9 * r.norm());
    EXPECT_NEAR((r.y() * u.y() + r.z() * u.z()) / (rt * ut), -1.0, 1e-7);
  }
  EXPECT_LT(natural_map_residual(W, u, mu, r), 1e-8 * (r.norm() + 1e-300));
}

Mat3 random_delassus(Rng& rng) {
  Mat3 a;
  for (int i = 0; i < 9; ++i)
    a.data()[i] = rng.uniform(-1.0, 1.0);
  return a * a.transpose() + 0.2 * Mat3::Identity();
}

TEST(LocalCoulombSolver, SeparatingContactHasNoImpulse) {
  const Vec3 r = solve_coulomb_contact(Mat3::Identity(), Vec3(0.1, 0.5, -0.2), 0.3, Vec3::Zero());
  EXPECT_EQ(r, Vec3::Zero());
}

TEST(LocalCoulombSolver, ApproachingWithoutSlipSticks) {
  const Mat3 W = Mat3::Identity();
  const Vec3 q(-1.0, 0.1, 0.0);  // |u_t| well inside the cone
  const Vec3 r = solve_coulomb_contact(W, q, 0.5, Vec3::Zero());
  EXPECT_NEAR(r.x(), 1.0, 1e-14);
  EXPECT_NEAR(r.y(), -0.1, 1e-14);
  expect_coulomb_solution(W, q, 0.5, r);
}

TEST(LocalCoulombSolver, FastSlipSlidesOnTheConeBoundary) {
  const Mat3 W = Mat3::Identity();
  const Vec3 q(-1.0, 2.0, 1.0);
  const Vec3 r = solve_coulomb_contact(W, q, 0.3, Vec3::Zero());
  EXPECT_NEAR(r.x(), 1.0, 1e-12);  // W diagonal: normal decoupled
  expect_coulomb_solution(W, q, 0.3, r);
}

TEST(LocalCoulombSolver, RandomCoupledProblemsSatisfyTheContactLaws) {
  Rng rng(31);
  int fallbacks = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Mat3 W = random_delassus(rng);
    const Vec3 q(rng.uniform(-1.0, 0.2), rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0));
    const double mu = rng.uniform(0.05, 1.0);
    const Vec3 start(rng.uniform(0.0, 1.0), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5));
    bool fallback = false;
    const Vec3 r = solve_coulomb_contact(W, q, mu, start, &fallback);
    fallbacks += fallback;
    expect_coulomb_solution(W, q, mu, r);
  }
  EXPECT_LT(fallbacks, 20);  // the semismooth Newton method does the work
}

}  // namespace
}  // namespace crush::dynamics
