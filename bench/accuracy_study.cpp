// What accuracy costs in time: two knobs that a scene sets, each against an error measured
// on physics with a known answer or a converged reference.
//  A. Time step h: a paper-shaped grain under a quasi-static force ramp breaks when -sigma_zz
//     reaches its Weibull strength; error = |sigma_zz^c / sigma_C* - 1| (mean of 5 grains).
//  B. Solver tolerance: 50 grains deposited in a cylinder and loaded by the paper's force
//     ramp for 500 steps; error = plate position and bottom-plate force against a run at
//     tolerance 1e-8, and the final normalised natural-map residual.
//   ./build/dev/bench/accuracy_study
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "support/grain_lattice.h"
#include "support/uniaxial_compression.h"
#include "support/world_settings.h"

namespace {

using namespace crush;
double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void time_step_study() {
  std::printf("## A. time step h (quasi-static breakage at the Weibull strength)\n\n");
  std::printf("| h [s] | mean |sigma_zz^c / sigma_C* - 1| | worst | wall clock per grain [s] |\n");
  std::printf("| --- | --- | --- | --- |\n");
  for (const double h_seconds : {1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 4e-4}) {
    const double h = h_seconds / 0.050508;
    const int ramp_steps = static_cast<int>(std::lround(2000 * testing::kPaperTimeStep / h));
    double mean = 0.0, worst = 0.0;
    const auto start = std::chrono::steady_clock::now();
    const int grains = 5;
    for (int seed = 1; seed <= grains; ++seed) {
      const auto first = testing::compress_until_first_break(
          {1.0, 0.9, 0.85, 20}, static_cast<std::uint64_t>(seed), fracture::FractureSettings{},
          ramp_steps, h);
      const double error =
          first.broke ? std::abs(-first.sigma_zz / first.compressive_strength - 1.0) : INFINITY;
      mean += error / grains;
      worst = std::max(worst, error);
    }
    std::printf("| %.0e | %.2e | %.2e | %.3f |\n", h_seconds, mean, worst,
                seconds_since(start) / grains);
  }
}

struct BedResult {
  std::vector<dynamics::Vec3> positions;  // grain centres at the end
  double mean_bottom_force, residual, seconds_per_step, sweeps_per_step;
};

BedResult run_bed(dynamics::World& world) {
  double sweeps = 0.0, residual = 0.0, bottom = 0.0;
  const int steps = 500;
  const auto start = std::chrono::steady_clock::now();
  for (int step = 0; step < steps; ++step) {
    auto report = world.step();
    if (!report)
      return {{}, NAN, NAN, NAN, NAN};
    sweeps += report->solver.sweeps;
    residual = report->solver.residual;
    bottom += report->wall_force[dynamics::kBottomPlate].z() / steps;
  }
  std::vector<dynamics::Vec3> positions;
  for (const dynamics::Body& b : world.bodies())
    positions.push_back(b.position);
  return {positions, bottom, residual, seconds_since(start) / steps, sweeps / steps};
}

void tolerance_study() {
  std::printf("\n## B. solver tolerance (50 grains, paper force ramp, 500 steps)\n\n");
  std::printf(
      "| tolerance | sweeps per step | ms per step | mean grain position error [grain sizes] | "
      "mean bottom-plate force error (relative) | final residual |\n");
  std::printf("| --- | --- | --- | --- | --- | --- |\n");
  // One deposition (at the default 1e-4), then each tolerance continues from the same state.
  dynamics::WorldSettings deposition_settings = testing::world_settings();
  deposition_settings.time_step = testing::kPaperTimeStep;
  deposition_settings.grain_friction = 0.4;
  dynamics::World deposited(
      deposition_settings,
      dynamics::Container{0.0, std::nullopt, collision::CylinderWall{0.0, 0.0, 4.5}});
  testing::add_lattice_of_grains(deposited, 50, 4.5, 5);
  for (int step = 0; step < 5000; ++step)
    (void)deposited.step();
  dynamics::TopPlate plate;
  plate.mode = dynamics::TopPlateMode::kForce;
  plate.mass = 25.0;
  plate.height = testing::highest_vertex(deposited) + 0.01;
  plate.force_rate = 1200.0 / 0.38281 * 0.050508;
  (void)deposited.place_top_plate(plate);
  auto with_tolerance = [&](double tolerance) {
    dynamics::WorldSettings settings = deposited.settings();
    settings.solver.tolerance = tolerance;
    settings.solver.max_sweeps = 20000;
    dynamics::World world(settings, deposited.container());
    ByteWriter out;
    deposited.save(out);
    const auto bytes = out.take();
    ByteReader in(bytes);
    (void)world.restore(in);
    return run_bed(world);
  };
  const BedResult reference = with_tolerance(1e-8);
  for (const double tolerance : {1e-2, 1e-3, 1e-4, 1e-5, 1e-6}) {
    const BedResult r = with_tolerance(tolerance);
    double position_error = 0.0;
    for (std::size_t i = 0; i < r.positions.size(); ++i) {
      position_error += (r.positions[i] - reference.positions[i]).norm() / 2.0 /
                        static_cast<double>(r.positions.size());
    }
    std::printf("| %.0e | %.1f | %.2f | %.2e | %.2e | %.1e |\n", tolerance, r.sweeps_per_step,
                1e3 * r.seconds_per_step, position_error,
                std::abs(r.mean_bottom_force / reference.mean_bottom_force - 1.0), r.residual);
  }
  std::printf("| 1e-08 (reference) | %.1f | %.2f | 0 | 0 | %.1e |\n", reference.sweeps_per_step,
              1e3 * reference.seconds_per_step, reference.residual);
}

}  // namespace

int main() {
  time_step_study();
  tolerance_study();
  return 0;
}
