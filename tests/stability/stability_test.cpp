// Hard cases stay numerically stable: fast impacts, sizes two decades apart, a numerical
// breakdown reported instead of carried on, and (issue 11, item 8) mass ratios, slivers, a load
// step, a grain in the wall, a grain touching both plates, nearly coincident vertices, the time
// step at both edges of its range, 12 generations of splits, a heap of 256 eighth-generation
// fragments and a plate with nothing beneath it. Each case says what it found.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "crush/dynamics/world.h"
#include "crush/geometry/grain_generator.h"
#include "crush/geometry/mass_properties.h"
#include "crush/geometry/plane_split.h"
#include "support/grain_lattice.h"
#include "support/world_settings.h"

namespace crush::dynamics {
namespace {

using testing::kPaperTimeStep;

geometry::ConvexPolyhedron paper_grain(double scale, std::uint64_t seed) {
  Rng rng(seed);
  return geometry::random_ellipsoid_grain({scale, 0.9 * scale, 0.85 * scale, 20}, rng).value();
}

Body placed(const geometry::ConvexPolyhedron& shape, const Vec3& at) {
  Body body = make_grain(shape, 1.0).value();
  body.position = at;
  return body;
}

bool finite_state(const World& world) {
  for (const Body& b : world.bodies()) {
    if (!b.position.allFinite() || !b.velocity.allFinite() || !b.angular_velocity.allFinite() ||
        !b.orientation.coeffs().allFinite()) {
      return false;
    }
  }
  return true;
}

TEST(Stability, AFastImpactStaysFiniteWithPenetrationBoundedByOneStepOfTravel) {
  WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  World world(settings, Container{});
  Body body = placed(paper_grain(1.0, 3), Vec3(0, 0, 3.0));
  body.velocity = Vec3(0.5, 0.0, -40.0);  // 40 l_c / t_c = 20 m/s
  body.angular_velocity = Vec3(3.0, -2.0, 5.0);
  world.add_body(body);
  double deepest = 0.0;
  for (int step = 0; step < 4000; ++step) {
    Result<StepReport> report = world.step();
    ASSERT_TRUE(report.ok()) << report.error().message;
    ASSERT_TRUE(finite_state(world)) << "step " << step;
    for (const ContactRecord& c : world.contacts())
      deepest = std::min(deepest, c.gap);
  }
  // theta = 1/2 lets a contact close within half a step of travel at most.
  EXPECT_GT(deepest, -0.5 * 40.0 * kPaperTimeStep * 1.5);
  // No energy was created by the impact (g = 1, potential zero at the plate).
  const Body& after = world.bodies()[0];
  EXPECT_LT(after.kinetic_energy() + after.mass * after.position.z(),
            body.kinetic_energy() + body.mass * body.position.z());
}

TEST(Stability, AGrainOneHundredTimesSmallerRestsOnALargeOneWithItsOwnWeight) {
  WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  World world(settings, Container{});
  const auto large = paper_grain(1.0, 5);
  const auto small = paper_grain(0.01, 6);
  world.add_body(placed(large, Vec3(0, 0, 1.0)));
  for (int step = 0; step < 3000; ++step)
    ASSERT_TRUE(world.step().ok());  // the large one settles
  const double top = world.highest_grain_point();
  // Drop the small grain just above the large one's highest vertex.
  Body pebble = placed(small, Vec3::Zero());
  double lowest = INFINITY;
  for (const auto& v : pebble.shape->polyhedron.vertices()) {
    lowest = std::min(lowest, (pebble.orientation * v).z());
  }
  const Eigen::Isometry3d pose = world.bodies()[0].pose();
  Vec3 apex = Vec3::Zero();
  for (const auto& v : world.bodies()[0].shape->polyhedron.vertices()) {
    if ((pose * v).z() >= top - 1e-12)
      apex = pose * v;
  }
  pebble.position = Vec3(apex.x(), apex.y(), top - lowest + 1e-4 * 0.01);
  const int pebble_index = world.add_body(pebble);
  for (int step = 0; step < 6000; ++step) {
    ASSERT_TRUE(world.step().ok());
    ASSERT_TRUE(finite_state(world));
  }
  // If the pebble stayed on the grain, the grain-grain contacts carry its weight; if it slid
  // off it rests on the plate: either way its weight is carried to 1e-6 relative.
  Vec3 carried = Vec3::Zero();
  for (const ContactRecord& c : world.contacts()) {
    if (c.body_b == pebble_index)
      carried += c.impulse;
    if (c.body_a == pebble_index)
      carried -= c.impulse;
  }
  carried /= settings.time_step;
  const double weight = world.bodies()[pebble_index].mass;  // g = 1
  EXPECT_NEAR(carried.z() / weight, 1.0, 1e-6);
  EXPECT_LT(std::abs(world.bodies()[pebble_index].velocity.z()), 1e-6);
}

// Kinetic plus potential energy of the grains (g = 1 along -z, potential zero at the plate).
double mechanical_energy(const World& world) {
  double energy = 0.0;
  for (const Body& b : world.bodies())
    energy += b.kinetic_energy() + b.mass * b.position.z();
  return energy;
}

// Steps the world, asserting after every step a finite state and no gain of mechanical energy
// (or of `energy`) beyond 1e-9 of `scale` (a weight times one unit of height); keeps the reports
// if asked. Call it inside ASSERT_NO_FATAL_FAILURE.
void step_finite_without_energy_gain(World& world, int steps, double scale,
                                     std::vector<StepReport>* reports = nullptr,
                                     double (*energy)(const World&) = mechanical_energy) {
  double previous = energy(world);
  for (int step = 0; step < steps; ++step) {
    Result<StepReport> report = world.step();
    ASSERT_TRUE(report.ok()) << report.error().message;
    ASSERT_TRUE(finite_state(world)) << "step " << step;
    const double now = energy(world);
    ASSERT_LT(now, previous + 1e-9 * scale)
        << "step " << step << ": gained " << (now - previous) / scale << " of the scale";
    previous = now;
    if (reports)
      reports->push_back(*report);
  }
}

// The most energy one step of the Moreau-Jean scheme can create at touching contacts
// (docs/contact_dynamics.md, "Energy at a touching contact"): (h^2 / 8) sum_i m_i a_i^2, where
// a_i is the acceleration of body i's points that its contacts hold back within the step, its
// load per unit mass (gravity and any applied force) plus the centripetal |w|^2 R of its
// farthest vertex; a force plate adds (F + m_p g)^2 / m_p. It is O(h^2) a step, and it is zero
// for a scheme that conserves energy at contacts exactly, which Moreau-Jean does not.
double contact_work_bound(const World& world) {
  const double h = world.settings().time_step;
  const Vec3 gravity = world.settings().gravity;
  double sum = 0.0;
  for (const Body& body : world.bodies()) {
    const double load = (gravity + body.applied_force / body.mass).norm();
    const double a = load + body.angular_velocity.squaredNorm() * body.shape->bounding_radius;
    sum += body.mass * a * a;
  }
  if (world.container().top_plate && world.container().top_plate->mode == TopPlateMode::kForce) {
    const TopPlate& plate = *world.container().top_plate;
    const double load = world.applied_plate_load() + plate.mass * gravity.norm();
    sum += load * load / plate.mass;
  }
  return h * h / 8.0 * sum;
}

// The energy a run gained: the sum of its steps' gains and the largest of them.
struct EnergyLedger {
  double total = 0.0;
  double largest = 0.0;
};

// As step_finite_without_energy_gain, for the cases where a grain comes to rest on a contact it
// pivots or rocks on: no step gains more than contact_work_bound (plus 1e-9 of `scale`), and
// `ledger`, if given, receives what the steps gained. Call it inside ASSERT_NO_FATAL_FAILURE.
void step_finite_within_contact_work(World& world, int steps, double scale,
                                     EnergyLedger* ledger = nullptr,
                                     std::vector<StepReport>* reports = nullptr,
                                     double (*energy)(const World&) = mechanical_energy) {
  double previous = energy(world);
  EnergyLedger gained;
  for (int step = 0; step < steps; ++step) {
    const double bound = contact_work_bound(world);
    Result<StepReport> report = world.step();
    ASSERT_TRUE(report.ok()) << report.error().message;
    ASSERT_TRUE(finite_state(world)) << "step " << step;
    const double now = energy(world);
    ASSERT_LT(now, previous + bound + 1e-9 * scale)
        << "step " << step << ": gained " << (now - previous) / scale << " of the scale, the bound is "
        << bound / scale;
    gained.total += std::max(now - previous, 0.0);
    gained.largest = std::max(gained.largest, now - previous);
    previous = now;
    if (reports)
      reports->push_back(*report);
  }
  if (ledger)
    *ledger = gained;
}

// A paper grain dropped just above the bottom plate and left 2 000 steps to come to rest.
void settle_a_paper_grain(World& world, std::uint64_t seed) {
  world.add_body(placed(paper_grain(1.0, seed), Vec3(0, 0, 0.9)));
  for (int step = 0; step < 2000; ++step)
    ASSERT_TRUE(world.step().ok());
}

// The upward force the bottom plate exerted on the grains in the last step.
double bottom_plate_force(const World& world) {
  double impulse = 0.0;
  for (const ContactRecord& c : world.contacts()) {
    if (c.body_a == -1 - kBottomPlate)
      impulse += c.impulse.z();
  }
  return impulse / world.settings().time_step;
}

double lowest_vertex(const Body& body) {
  double lowest = INFINITY;
  for (const auto& v : body.shape->polyhedron.vertices())
    lowest = std::min(lowest, (body.pose() * v).z());
  return lowest;
}

// A heavy grain dropped on a light one on the bottom plate, mass ratios 1:1e3 and 1:1e6: the
// light one is the worst case for Gauss-Seidel (its contacts must carry a load far above its
// weight). Gauss-Seidel alone drains the heavy grain's momentum through the light one by a
// factor of about 1 / (1 + m / M) a sweep; the landing steps ended at the sweep cap and the
// capped iterates gained energy (1:1e3: 3.6e-4 of the scale at step 573; found 2026-12-16,
// issue 11). The light body's contacts are now solved as one block (light_body_blocks.h), and
// the pair gains no energy. What the run does: the heavy grain lands off-centre (step 290,
// normals 8 to 14 degrees from vertical) and tips the light one out from under it, which ends
// 2.3 l_c away. So the test asks for no sinking, into the plate or into each other, not for the
// light grain to carry the heavy one; LightBodyBlock in nsgs_test.cpp checks a carried load.
class MassRatio : public ::testing::TestWithParam<double> {};

TEST_P(MassRatio, AHeavyGrainOnALightOneStaysFiniteGainsNoEnergyAndSinksIntoNothing) {
  const double ratio = GetParam();
  WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  settings.grain_friction = 0.4;
  World world(settings, Container{});
  ASSERT_NO_FATAL_FAILURE(settle_a_paper_grain(world, 11));
  Body heavy = make_grain(paper_grain(1.0, 12), ratio).value();
  heavy.position = Vec3(0.05, -0.03, 0.0);
  heavy.position.z() = world.highest_grain_point() - lowest_vertex(heavy) + 1e-3;
  const int heavy_index = world.add_body(heavy);
  const int steps = 3000;
  std::vector<StepReport> reports;
  ASSERT_NO_FATAL_FAILURE(
      step_finite_without_energy_gain(world, steps, world.bodies()[heavy_index].mass, &reports));
  std::int64_t sweeps = 0;
  int capped = 0;
  for (const StepReport& report : reports) {
    sweeps += report.solver.sweeps;
    capped += !report.solver.converged;
  }
  // Neither grain sank into the plate, and no contact is deeper than the scheme's tolerance.
  for (const Body& body : world.bodies())
    EXPECT_GT(lowest_vertex(body), -0.01);
  for (const ContactRecord& contact : world.contacts())
    EXPECT_GT(contact.gap, -0.01) << "bodies " << contact.body_a << "-" << contact.body_b;
  EXPECT_LT(capped, steps / 20);
  // Its cost, for the record (ctest --output-on-failure shows it; the suite's XML keeps it).
  RecordProperty("sweeps_per_step", std::to_string(static_cast<double>(sweeps) / steps));
  RecordProperty("capped_steps", std::to_string(capped));
}

INSTANTIATE_TEST_SUITE_P(Ratios, MassRatio, ::testing::Values(1e3, 1e6),
                         [](const ::testing::TestParamInfo<double>& ratio) {
                           return ratio.param > 1e4 ? std::string("OneToAMillion")
                                                   : std::string("OneToAThousand");
                         });

// A sliver a hundred times wider than thick, dropped tilted and spinning onto the plate with
// friction (found 2026-12-16, issue 11). It lands on one corner and pivots on it for about
// 0.15 t_c before it falls flat; every step of that pivot gains energy, by up to 4.3e-8 of
// m g l_c a step and 5.9e-6 in all at the paper's step. That is the contact work of the scheme
// (docs/contact_dynamics.md, "Energy at a touching contact"): each step is under
// contact_work_bound, and the sum is a first-order error, halved when the step is halved. A
// drift or an instability would not converge.
struct SliverRun {
  EnergyLedger gained;
  double dissipated = 0.0;  // the mechanical energy lost from the drop to rest
  Body rest;
};

// Call it inside ASSERT_NO_FATAL_FAILURE.
void drop_the_sliver(double time_step, SliverRun& run) {
  WorldSettings settings = testing::world_settings();
  settings.time_step = time_step;
  settings.grain_friction = 0.3;
  World world(settings, Container{});
  Body sliver = make_grain(geometry::ConvexPolyhedron::box(1.0, 1.0, 0.01).value(), 1.0).value();
  sliver.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Vec3(1.0, 0.4, 0.0).normalized()));
  sliver.position = Vec3(0, 0, 0.0);
  sliver.position.z() = -lowest_vertex(sliver) + 0.05;
  sliver.angular_velocity = Vec3(0.0, 0.0, 2.0);
  world.add_body(sliver);
  const double start = mechanical_energy(world);
  const int steps = static_cast<int>(std::lround(8000.0 * kPaperTimeStep / time_step));
  ASSERT_NO_FATAL_FAILURE(
      step_finite_within_contact_work(world, steps, world.bodies()[0].mass, &run.gained));
  run.dissipated = start - mechanical_energy(world);
  run.rest = world.bodies()[0];
}

TEST(Stability, ASliverOneHundredTimesThinnerThanWideSettlesFlatAndFinite) {
  SliverRun paper;
  ASSERT_NO_FATAL_FAILURE(drop_the_sliver(kPaperTimeStep, paper));
  // Flat on the plate: its centre half a thickness up, its lowest corner at the plate.
  EXPECT_NEAR(paper.rest.position.z(), 0.005, 1e-3);
  EXPECT_GT(lowest_vertex(paper.rest), -1e-3);
  EXPECT_LT(paper.rest.velocity.norm(), 1e-3);
  // The energy its pivot gained is first order in the step: it halves with the step.
  SliverRun half;
  ASSERT_NO_FATAL_FAILURE(drop_the_sliver(0.5 * kPaperTimeStep, half));
  ASSERT_GT(half.gained.total, 0.0);
  EXPECT_NEAR(paper.gained.total / half.gained.total, 2.0, 0.25);
  // And small beside what the landing dissipates.
  EXPECT_LT(paper.gained.total, 1e-4 * paper.dissipated);
  RecordProperty("energy_gained_at_paper_step", std::to_string(paper.gained.total));
}

// A force plate that starts at a million times the grain's weight on a grain at rest (found
// 2026-12-16, issue 11). The plate touches the grain at one off-centre point, and at the paper's
// step the first converged step spun the grain at |w| = 160 rad/t_c, the second at 750
// (0.7 rad in the step): vertices turned into the plate within a step, unseen by the detection
// at its start, and the plate ended 0.9 l_c deep in the grain. The load flips the grain within
// one step, so a step is halved while its motion would outrun the wall contacts (World::step):
// the first two steps are. The grain tips a little, and the plate stops on it.
TEST(Stability, AMillionFoldLoadStepNeverPushesThePlateThroughTheGrain) {
  WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  settings.grain_friction = 0.4;
  World world(settings, Container{});
  ASSERT_NO_FATAL_FAILURE(settle_a_paper_grain(world, 21));
  const double weight = world.bodies()[0].mass;
  TopPlate plate;
  plate.mode = TopPlateMode::kForce;
  plate.mass = 1.0;
  plate.height = world.highest_grain_point() + 1e-3;
  plate.force_at_start = 1e6 * weight;
  ASSERT_TRUE(world.place_top_plate(plate).ok());
  // Penetration within a contact's alert distance, 5% of the grain's bounding radius.
  const double allowed = 0.05 * world.bodies()[0].shape->bounding_radius;
  int halved_steps = 0;
  for (int step = 0; step < 1000; ++step) {
    Result<StepReport> report = world.step();
    ASSERT_TRUE(report.ok()) << report.error().message;
    ASSERT_TRUE(finite_state(world)) << "step " << step;
    ASSERT_TRUE(std::isfinite(world.top_plate_height()));
    // Rigid grain: the plate never passes into it, nor the grain into the bottom plate.
    ASSERT_LT(world.highest_grain_point() - world.top_plate_height(), allowed) << "step " << step;
    ASSERT_GT(lowest_vertex(world.bodies()[0]), -allowed) << "step " << step;
    halved_steps += report->sub_steps > 1;
  }
  // The plate has stopped on it, and the bottom carries the load.
  EXPECT_LT(std::abs(world.top_plate_velocity()), 1e-3);
  EXPECT_NEAR(bottom_plate_force(world) / (plate.force_at_start + weight + plate.mass), 1.0,
              1e-3);
  EXPECT_GT(halved_steps, 0);
  RecordProperty("halved_steps", std::to_string(halved_steps));
}

// A grain that starts overlapping the cylinder wall by half its size: no velocity is injected to
// push it out (penetration is never corrected by a velocity), so it gains no energy, stays
// finite and does not move further out.
TEST(Stability, AGrainStartedHalfwayIntoTheCylinderWallGainsNoEnergy) {
  WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  settings.grain_friction = 0.4;
  settings.wall_friction = 0.2;
  const double radius = 3.0;
  World world(settings, Container{0.0, std::nullopt, collision::CylinderWall{0.0, 0.0, radius}});
  world.add_body(placed(paper_grain(1.0, 31), Vec3(radius - 0.5, 0.0, 2.0)));
  ASSERT_NO_FATAL_FAILURE(step_finite_without_energy_gain(world, 6000, world.bodies()[0].mass));
  const Body& grain = world.bodies()[0];
  EXPECT_LE(std::hypot(grain.position.x(), grain.position.y()), radius - 0.5 + 1e-6);
  EXPECT_GT(lowest_vertex(grain), -0.01);
}

// The pieces of `shape` after `generations` rounds in which every piece is split through its
// centroid across its longest direction (the paper's n_I; fracture.h): 2^generations pieces in
// place, tiling the shape, each given to make_grain where it lies.
std::vector<geometry::ConvexPolyhedron> split_generations(const geometry::ConvexPolyhedron& shape,
                                                          int generations) {
  std::vector<geometry::ConvexPolyhedron> pieces{shape};
  for (int g = 0; g < generations; ++g) {
    std::vector<geometry::ConvexPolyhedron> next;
    for (const geometry::ConvexPolyhedron& piece : pieces) {
      const geometry::MassProperties mass = geometry::mass_properties(piece);
      const Vec3 longest = mass.principal_axes.col(0);
      Result<geometry::SplitResult> halves =
          geometry::split(piece, geometry::Plane::through(mass.centroid, longest));
      EXPECT_TRUE(halves.ok()) << "generation " << g << ": " << halves.error().message;
      if (!halves.ok())
        return {};
      next.push_back(halves->behind);
      next.push_back(halves->front);
    }
    pieces = std::move(next);
  }
  return pieces;
}

// The grains' mechanical energy plus the force plate's: its kinetic energy, its weight's
// potential and the potential F h of its constant force (the work it can still do).
double energy_with_force_plate(const World& world) {
  const TopPlate& plate = *world.container().top_plate;
  const double v = world.top_plate_velocity();
  return mechanical_energy(world) + 0.5 * plate.mass * v * v +
         (plate.mass + plate.force_at_start) * world.top_plate_height();
}

// The world of the case below at the step `time_step`: a grain created touching both plates,
// under a force plate at ten times its weight (returned in `plate`).
World grain_between_the_plates(double time_step, TopPlate& plate) {
  WorldSettings settings = testing::world_settings();
  settings.time_step = time_step;
  settings.grain_friction = 0.4;
  World world(settings, Container{});
  Body grain = placed(paper_grain(1.0, 41), Vec3::Zero());
  grain.position.z() = -lowest_vertex(grain);  // touching the bottom plate
  world.add_body(grain);
  plate.mode = TopPlateMode::kForce;
  plate.mass = 0.1;
  plate.height = world.highest_grain_point();  // touching the top of the grain
  plate.force_at_start = 10.0 * world.bodies()[0].mass;
  EXPECT_TRUE(world.place_top_plate(plate).ok());
  return world;
}

// Issue 11 item 8: a grain created touching both plates (zero gap at the bottom and the top), a
// force plate at ten times its weight on it. The grain touches each plate at one vertex, so the
// off-axis load tips it over (rotation from the first step) and the plate follows it down;
// the plate's work goes into the grain, so the energy checked includes the plate's.
// Found 2026-12-16 (issue 11): while it rocks to rest (steps 1162 to 1919) six steps gain
// energy, up to 2.3e-6 of F l_c a step and 8.5e-6 in all (F = 10 weights), each under the
// scheme's contact_work_bound; at half the step the largest is 5.7e-7, at a quarter 1.5e-7
// (docs/contact_dynamics.md, "Energy at a touching contact"). It is at rest by step 3 000.
TEST(Stability, AGrainCreatedTouchingBothPlatesStaysBetweenThemWithinTheSchemesContactWork) {
  TopPlate plate;
  World world = grain_between_the_plates(kPaperTimeStep, plate);
  const double top = plate.height;
  const int steps = 4000;
  std::vector<StepReport> reports;
  EnergyLedger gained;
  ASSERT_NO_FATAL_FAILURE(step_finite_within_contact_work(
      world, steps, plate.force_at_start, &gained, &reports, energy_with_force_plate));
  // Within bounds: the plate stays above the grain and the grain above the bottom plate (a
  // contact may close within one step of travel), and once it has tipped over the bottom plate
  // carries the plate's force and both weights.
  EXPECT_GT(world.top_plate_height(), world.highest_grain_point() - 1e-2);
  EXPECT_GT(lowest_vertex(world.bodies()[0]), -1e-2);
  EXPECT_LT(world.top_plate_height(), top);
  EXPECT_NEAR(bottom_plate_force(world) / (plate.force_at_start + plate.mass +
                                           world.bodies()[0].mass),
              1.0, 1e-3);
  // The largest step's gain is second order in the step: at half the step, a quarter
  // (measured 0.24; the events differ, so a half is asked).
  TopPlate half_plate;
  World half = grain_between_the_plates(0.5 * kPaperTimeStep, half_plate);
  EnergyLedger half_gained;
  ASSERT_NO_FATAL_FAILURE(step_finite_within_contact_work(
      half, 2 * steps, half_plate.force_at_start, &half_gained, nullptr, energy_with_force_plate));
  ASSERT_GT(gained.largest, 0.0);
  EXPECT_LT(half_gained.largest, 0.5 * gained.largest);
  std::int64_t sweeps = 0;
  for (const StepReport& report : reports)
    sweeps += report.solver.sweeps;
  RecordProperty("sweeps_per_step", std::to_string(static_cast<double>(sweeps) / steps));
  RecordProperty("energy_gained_of_F_l_c", std::to_string(gained.total / plate.force_at_start));
  RecordProperty("largest_gain_at_half_step_over_paper_step",
                 std::to_string(half_gained.largest / gained.largest));
}

// How a drop checks the energy: no gain beyond round-off, or none beyond the scheme's contact
// work (a grain that rocks or pivots before it rests).
enum class EnergyCheck { kNoGain, kWithinContactWork };

// Drops `body` from `drop` l_c above the bottom plate (grain friction `friction`), steps it with
// the energy check `check`, and expects it at rest on the plate (within a contact's one step of
// travel). Call it inside ASSERT_NO_FATAL_FAILURE.
void drop_until_at_rest(Body body, double drop, double friction, int steps,
                        EnergyCheck check = EnergyCheck::kNoGain) {
  WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  settings.grain_friction = friction;
  World world(settings, Container{});
  body.position.z() += drop - lowest_vertex(body);
  world.add_body(body);
  const double weight = world.bodies()[0].mass;
  if (check == EnergyCheck::kNoGain)
    ASSERT_NO_FATAL_FAILURE(step_finite_without_energy_gain(world, steps, weight));
  else
    ASSERT_NO_FATAL_FAILURE(step_finite_within_contact_work(world, steps, weight));
  EXPECT_GT(lowest_vertex(world.bodies()[0]), -1e-3);
  EXPECT_LT(world.bodies()[0].velocity.norm(), 1e-3);
}

// Issue 11 item 8: explicit vertices closer than the hull's merge tolerance (1e-9 of the size)
// and just above it (1e-7): the hull merges the first and keeps the second, and both are valid
// polyhedra with the box's volume.
geometry::ConvexPolyhedron box_with_twin_vertices(double separation) {
  std::vector<Vec3> points;
  for (int x : {-1, 1})
    for (int y : {-1, 1})
      for (int z : {-1, 1}) {
        points.emplace_back(0.5 * x, 0.4 * y, 0.3 * z);
        points.emplace_back(0.5 * x + separation, 0.4 * y - separation, 0.3 * z + separation);
      }
  Result<geometry::ConvexPolyhedron> hull = geometry::ConvexPolyhedron::hull(points);
  EXPECT_TRUE(hull.ok()) << separation << ": " << hull.error().message;
  return hull.ok() ? *hull : geometry::ConvexPolyhedron::box(1.0, 0.8, 0.6).value();
}

TEST(Stability, NearlyCoincidentExplicitVerticesAreMergedOrKeptInAValidHull) {
  const geometry::ConvexPolyhedron merged = box_with_twin_vertices(1e-12);
  EXPECT_TRUE(merged.validate().ok());
  EXPECT_EQ(merged.vertices().size(), 8u);
  const geometry::ConvexPolyhedron kept = box_with_twin_vertices(1e-7);
  EXPECT_TRUE(kept.validate().ok());
  EXPECT_GT(kept.vertices().size(), 8u);
  for (const auto* hull : {&merged, &kept})
    EXPECT_NEAR(geometry::mass_properties(*hull).volume, 1.0 * 0.8 * 0.6, 1e-6);
}

// Both grains dropped tilted onto the plate rest there, finite. Found 2026-12-16 (issue 11):
// both (1e-12 and 1e-7) gain energy in six steps as they rock onto a face (steps 1072 to 1099,
// up to 4.1e-8 of their weight times l_c, 1.5e-7 in all), each under the scheme's
// contact_work_bound (docs/contact_dynamics.md, "Energy at a touching contact"); at half the
// step no step gains.
TEST(Stability, NearlyCoincidentExplicitVerticesMakeAGrainThatRestsOnThePlate) {
  for (const double separation : {1e-12, 1e-7}) {
    SCOPED_TRACE("separation " + std::to_string(separation * 1e12) + "e-12");
    Body grain = make_grain(box_with_twin_vertices(separation), 1.0).value();
    grain.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Vec3(1.0, 2.0, 0.5).normalized()));
    ASSERT_NO_FATAL_FAILURE(
        drop_until_at_rest(grain, 0.2, 0.3, 4000, EnergyCheck::kWithinContactWork));
  }
}

// Issue 11 item 8: the time step at both edges of its range, solver.time_step in [1e-8, 1e-2] s
// (scene_spec.h): a grain dropped onto the plate from 0.1 l_c. At 1e-2 s (0.2 t_c, 200 times
// the paper's step) the fall takes one or two steps; at 1e-8 s the 3 000 steps cover 3e-5 s,
// a grain starting to fall.
TEST(Stability, TheTimeStepAtBothEdgesOfItsRangeStaysFiniteAndGainsNoEnergy) {
  const double t_c = 0.050508;  // s
  for (const double seconds : {1e-2, 1e-8}) {
    WorldSettings settings = testing::world_settings();
    settings.time_step = seconds / t_c;
    settings.grain_friction = 0.4;
    World world(settings, Container{});
    Body grain = placed(paper_grain(1.0, 43), Vec3::Zero());
    grain.position.z() = -lowest_vertex(grain) + 0.1;
    grain.angular_velocity = Vec3(0.0, 0.0, 1.0);
    world.add_body(grain);
    const double start_height = world.bodies()[0].position.z();
    std::vector<StepReport> reports;
    ASSERT_NO_FATAL_FAILURE(
        step_finite_without_energy_gain(world, 3000, world.bodies()[0].mass, &reports))
        << seconds << " s";
    // Penetration within one step of travel at the impact speed (theta = 1/2; as the fast
    // impact above).
    const double impact_speed = std::sqrt(2.0 * 0.1) + settings.time_step;
    EXPECT_GT(lowest_vertex(world.bodies()[0]), -impact_speed * settings.time_step)
        << seconds << " s";
    EXPECT_LE(world.bodies()[0].position.z(), start_height + 1e-12) << seconds << " s";
    int capped = 0;
    for (const StepReport& report : reports)
      capped += !report.solver.converged;
    RecordProperty(seconds > 1e-3 ? "capped_steps_at_1e-2_s" : "capped_steps_at_1e-8_s",
                   std::to_string(capped));
  }
}

// Issue 11 item 8: 12 generations of splits. One lineage split 12 times through its centroid
// (the smaller child kept each time: 1/4096 of the volume or less, aspect ratios the plane rule
// makes), every generation a valid hull; the last fragment dropped onto the plate rests there.
TEST(Stability, TwelveGenerationsOfSplitsGiveAFragmentThatRestsOnThePlate) {
  geometry::ConvexPolyhedron piece = paper_grain(1.0, 47);
  const double volume = geometry::mass_properties(piece).volume;
  for (int generation = 1; generation <= 12; ++generation) {
    const geometry::MassProperties mass = geometry::mass_properties(piece);
    Result<geometry::SplitResult> halves = geometry::split(
        piece, geometry::Plane::through(mass.centroid, mass.principal_axes.col(0)));
    ASSERT_TRUE(halves.ok()) << "generation " << generation << ": " << halves.error().message;
    const double behind = geometry::mass_properties(halves->behind).volume;
    const double front = geometry::mass_properties(halves->front).volume;
    EXPECT_NEAR(behind + front, mass.volume, 1e-9 * mass.volume) << "generation " << generation;
    piece = behind < front ? halves->behind : halves->front;
    ASSERT_TRUE(piece.validate().ok()) << "generation " << generation;
  }
  const double fraction = geometry::mass_properties(piece).volume / volume;
  EXPECT_LE(fraction, std::pow(0.5, 12) * (1.0 + 1e-9));
  RecordProperty("volume_fraction", std::to_string(fraction));
  ASSERT_NO_FATAL_FAILURE(drop_until_at_rest(make_grain(piece, 1.0).value(), 0.01, 0.4, 3000));
}

// Issue 11 item 8: a heap of 256 eighth-generation fragments. A grain split 8 times over, every
// piece each time, gives 256 pieces that tile it with zero gaps; the heap is let fall from
// 0.001 l_c onto the plate inside a cylinder (it lands after ~45 steps) and starts to collapse.
// Kept short (100 steps; each step after the landing costs ~25 sweeps over ~6 000 contacts)
// so that it stays in the suite; its cost is recorded.
TEST(Stability, AHeapOf256EighthGenerationFragmentsCollapsesFiniteWithoutGainingEnergy) {
  const std::vector<geometry::ConvexPolyhedron> pieces = split_generations(paper_grain(1.0, 53), 8);
  ASSERT_EQ(pieces.size(), 256u);
  WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  settings.grain_friction = 0.4;
  World world(settings, Container{0.0, std::nullopt, collision::CylinderWall{0.0, 0.0, 2.0}});
  double lowest = INFINITY;
  for (const geometry::ConvexPolyhedron& piece : pieces) {
    for (const Vec3& v : piece.vertices())
      lowest = std::min(lowest, v.z());
  }
  double weight = 0.0;
  for (const geometry::ConvexPolyhedron& piece : pieces) {
    Body body = make_grain(piece, 1.0).value();
    body.position.z() += -lowest + 0.001;
    weight += body.mass;
    world.add_body(body);
  }
  const int steps = 100;
  std::vector<StepReport> reports;
  ASSERT_NO_FATAL_FAILURE(step_finite_without_energy_gain(world, steps, weight, &reports));
  int plate_contacts = 0;
  for (const ContactRecord& c : world.contacts())
    plate_contacts += c.body_a == -1 - kBottomPlate;
  EXPECT_GT(plate_contacts, 0) << "the heap has landed";
  for (const Body& b : world.bodies())
    EXPECT_GT(lowest_vertex(b), -0.05) << "a fragment passed into the plate";
  std::int64_t sweeps = 0, contacts = 0;
  int capped = 0;
  for (const StepReport& report : reports) {
    sweeps += report.solver.sweeps;
    contacts += report.contact_count;
    capped += !report.solver.converged;
  }
  RecordProperty("sweeps_per_step", std::to_string(static_cast<double>(sweeps) / steps));
  RecordProperty("contacts_per_step", std::to_string(static_cast<double>(contacts) / steps));
  RecordProperty("capped_steps", std::to_string(capped));
}

// Issue 11 item 8: a plate with nothing beneath it. A force plate over an empty oedometer falls
// under its load; it must stop at the bottom plate, finite, within one step of travel. (With
// grains that all leave, the run loop ends the run instead: RunLimits.AForcePlateWithNothing
// LeftBetweenThePlatesEndsTheRun.)
// (Found 2026-12-16: with no contact between the plates it fell through the bottom plate, to
// z = -20.56 l_c after 2 000 steps. The world now has one: World::find_plate_on_bottom.)
TEST(Stability, AForcePlateWithNothingBeneathItStopsAtTheBottomPlate) {
  WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  World world(settings, Container{});
  TopPlate plate;
  plate.mode = TopPlateMode::kForce;
  plate.mass = 1.0;
  plate.height = 1.0;
  plate.force_at_start = 10.0;
  ASSERT_TRUE(world.place_top_plate(plate).ok());
  for (int step = 0; step < 2000; ++step) {
    Result<StepReport> report = world.step();
    ASSERT_TRUE(report.ok()) << report.error().message;
    ASSERT_TRUE(std::isfinite(world.top_plate_height())) << "step " << step;
  }
  // Within one step of travel at the impact speed, sqrt(2 * 11 * 1) = 4.7 l_c/t_c.
  EXPECT_GT(world.top_plate_height(), -4.7 * settings.time_step) << "through the bottom plate";
  EXPECT_LT(std::abs(world.top_plate_velocity()), 1e-6);
}

TEST(Stability, ANonFiniteStateEndsTheStepWithAnErrorAndLeavesTheWorldAsItWas) {
  WorldSettings settings = testing::world_settings();
  settings.time_step = kPaperTimeStep;
  World world(settings, Container{});
  world.add_body(placed(paper_grain(1.0, 12), Vec3(0, 0, 0.9)));
  for (int step = 0; step < 500; ++step)
    ASSERT_TRUE(world.step().ok());
  world.bodies()[0].angular_velocity = Vec3(NAN, 0.0, 0.0);  // corrupt state
  const std::uint64_t before = world.state_hash();
  Result<StepReport> report = world.step();
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.error().code, ErrorCode::kInternal);
  EXPECT_NE(report.error().message.find("non-finite"), std::string::npos) << report.error().message;
  EXPECT_NE(report.error().message.find("contact"), std::string::npos) << report.error().message;
  EXPECT_EQ(world.state_hash(), before);
}

}  // namespace
}  // namespace crush::dynamics
