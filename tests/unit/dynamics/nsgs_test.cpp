#include "crush/dynamics/nsgs.h"

#include <cmath>

#include <gtest/gtest.h>

#include "crush/common/random.h"
#include "crush/dynamics/thread_team.h"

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

// A light cube between the fixed bottom and a heavy cube that falls onto it, four corner points
// on each face (hyperstatic), friction 0.4. Gauss-Seidel alone passes the heavy cube's momentum
// through the light one by a factor of about m / M a sweep, so it would need millions of sweeps
// at 1:1e6; solved as one block, the light cube's contacts stop the heavy one at once.
ContactProblem light_cube_under_a_heavy_one(double mass_ratio) {
  auto cube = [](double mass, const Vec3& position) {
    SolverBody body;
    body.position = position;
    body.inverse_mass = Vec3::Constant(1.0 / mass);
    body.inverse_inertia = Mat3::Identity() * 6.0 / mass;  // unit cube
    return body;
  };
  ContactProblem problem;
  problem.bodies.push_back(SolverBody{});  // the bottom plate: never moves
  problem.bodies.push_back(cube(1.0, Vec3(0, 0, 0.5)));
  problem.bodies.push_back(cube(mass_ratio, Vec3(0, 0, 1.5)));
  problem.bodies[2].velocity = Vec3(0.02, 0.0, -1.0);
  Mat3 frame;
  frame << 0, 0, 1, 1, 0, 0, 0, 1, 0;  // rows n, t1, t2
  for (int face = 0; face < 2; ++face) {
    for (const double x : {-0.5, 0.5}) {
      for (const double y : {-0.5, 0.5}) {
        SolverContact contact;
        contact.body_a = face;
        contact.body_b = face + 1;
        contact.frame = frame;
        contact.lever_a = Vec3(x, y, face == 0 ? 0.0 : 0.5);
        contact.lever_b = Vec3(x, y, -0.5);
        contact.friction = 0.4;
        compute_delassus(problem, contact);
        problem.contacts.push_back(contact);
      }
    }
  }
  return problem;
}

// A heavy slab falling onto `count` light unit cubes in a row on the fixed bottom, four corner
// points on each face, friction 0.4: a force-driven plate on the top grains of a bed.
ContactProblem heavy_slab_on_light_cubes(int count, double mass_ratio) {
  ContactProblem problem;
  problem.bodies.push_back(SolverBody{});  // the bottom plate: never moves
  const double width = 1.5 * count;  // cubes 1.5 apart along x, centred under the slab
  for (int i = 0; i < count; ++i) {
    SolverBody cube;
    cube.position = Vec3(1.5 * i - 0.5 * (width - 1.5), 0, 0.5);
    cube.inverse_mass = Vec3::Constant(1.0);
    cube.inverse_inertia = Mat3::Identity() * 6.0;
    problem.bodies.push_back(cube);
  }
  SolverBody slab;
  slab.position = Vec3(0, 0, 1.5);
  slab.inverse_mass = Vec3::Constant(1.0 / mass_ratio);
  slab.inverse_inertia = Mat3::Identity() * 12.0 / (mass_ratio * (width * width + 1.0));
  slab.velocity = Vec3(0.0, 0.0, -1.0);
  problem.bodies.push_back(slab);
  const int top = count + 1;
  Mat3 frame;
  frame << 0, 0, 1, 1, 0, 0, 0, 1, 0;  // rows n, t1, t2
  for (int i = 1; i <= count; ++i) {
    const Vec3 centre = problem.bodies[i].position;
    for (const double x : {-0.5, 0.5}) {
      for (const double y : {-0.5, 0.5}) {
        SolverContact below;  // bottom (a) - cube (b)
        below.body_a = 0;
        below.body_b = i;
        below.frame = frame;
        below.lever_a = Vec3(centre.x() + x, y, 0.0);
        below.lever_b = Vec3(x, y, -0.5);
        below.friction = 0.4;
        compute_delassus(problem, below);
        problem.contacts.push_back(below);
        SolverContact above = below;  // cube (a) - slab (b)
        above.body_a = i;
        above.body_b = top;
        above.lever_a = Vec3(x, y, 0.5);
        above.lever_b = Vec3(centre.x() + x, y, -0.5);
        compute_delassus(problem, above);
        problem.contacts.push_back(above);
      }
    }
  }
  return problem;
}

// A heavy body carried by many light ones together makes none of them light: the sweeps pass
// the fraction of its momentum they weigh to them at every sweep (light_body_blocks.h,
// kCarriedFraction). Sixty cubes under a slab 1 000 times as heavy weigh 6% of it: no blocks,
// and the sweeps alone stop the slab to the tolerance of a bed (1e-4 in the scenes; 1e-5 here,
// in 250 sweeps). They stall near 1e-6 on this slab, its 240 points hyperstatic, where the
// cubes' blocks reach 1e-8 in 15 sweeps: the price of the rule, measured on the beds as no
// change in the residual at their caps (docs/benchmarks.md, "The plate's blocks"). Four cubes
// weigh 0.4% of the slab: each is solved as a block, as the cube under a heavier one below.
TEST(LightBodyBlock, AHeavySlabCarriedByManyLightCubesMakesNoneOfThemLight) {
  SolverSettings settings;
  settings.tolerance = 1e-5;
  settings.max_sweeps = 2000;
  ContactProblem carried = heavy_slab_on_light_cubes(60, 1000.0);
  const SolverStats many = solve_nsgs(carried, settings, false, nullptr);
  EXPECT_EQ(many.block_solves, 0);
  EXPECT_TRUE(many.converged) << many.residual << " after " << many.sweeps << " sweeps";
  EXPECT_LT(carried.bodies.back().velocity.norm(), 1e-4);
  settings.tolerance = 1e-8;
  ContactProblem few = heavy_slab_on_light_cubes(4, 1000.0);
  const SolverStats blocked = solve_nsgs(few, settings, false, nullptr);
  EXPECT_GT(blocked.block_solves, 0);
  EXPECT_TRUE(blocked.converged) << blocked.residual << " after " << blocked.sweeps << " sweeps";
  EXPECT_LT(few.bodies.back().velocity.norm(), 1e-6);
}

class LightBodyBlock : public ::testing::TestWithParam<int> {};

TEST_P(LightBodyBlock, StopsAHeavyBodyOnALightOneAtAMillionToOne) {
  const double ratio = 1e6;
  ContactProblem problem = light_cube_under_a_heavy_one(ratio);
  SolverSettings settings;
  settings.tolerance = 1e-8;
  settings.threads = GetParam();
  settings.contacts_per_thread = 1;  // run the team on this small problem
  ThreadTeam team(settings.threads);
  const SolverStats stats = solve_nsgs(problem, settings, false, &team);
  EXPECT_TRUE(stats.converged) << stats.residual;
  EXPECT_LE(stats.sweeps, 50);
  EXPECT_GT(stats.block_solves, 0);
  // Everything ends at rest on the bottom plate; each face carries the heavy cube's momentum,
  // with the friction that stops its sideways drift inside the cone.
  EXPECT_LT(problem.bodies[2].velocity.norm(), 1e-6);
  EXPECT_LT(problem.bodies[1].velocity.norm(), 1e-6);
  for (int face = 0; face < 2; ++face) {
    Vec3 sum = Vec3::Zero();
    for (int point = 0; point < 4; ++point)
      sum += problem.contacts[4 * face + point].impulse;
    EXPECT_NEAR(sum.x() / ratio, 1.0, 1e-6) << "face " << face;
    EXPECT_NEAR(sum.y() / ratio, -0.02, 1e-6) << "face " << face;
    for (int point = 0; point < 4; ++point) {
      const Vec3& r = problem.contacts[4 * face + point].impulse;
      EXPECT_LE(std::hypot(r.y(), r.z()), 0.4 * r.x() * (1 + 1e-9));
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Threads, LightBodyBlock, ::testing::Values(1, 2));

}  // namespace
}  // namespace crush::dynamics
