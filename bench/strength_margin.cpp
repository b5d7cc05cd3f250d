// Where a bed's first grain breaks, for fixed and for drawn strengths, from one unbroken run.
//
//   ./build/bench/bench/strength_margin SCENE [realizations=1] [report_every_N=500]
//
// Runs the scene without its fracture stage and, after every loading step, measures each
// grain's failure ratio r (fracture::failure_ratio: effective stress over strength, at the
// scene's Pf) with the scene's own criterion, stress and branch vector. Until the first split
// the dynamics do not depend on the strengths, so one run answers both questions exactly:
//  - with the scene's fixed Pf the first grain breaks where max_i r_i first reaches 1;
//  - with Pf drawn uniformly per grain, grain i has broken by load F with probability
//    1 - (1 - Pf)^(R_i^m), R_i its largest r up to F, and no grain has broken with probability
//    exp(-lambda), lambda = -ln(1 - Pf) sum_i R_i^m. The drawn-Pf first break has its median
//    where lambda = ln 2.
// Prints one JSON object per realization: the load at each of those points, and a table of
// lambda, the expected number of broken grains and quantiles of R against the load. Each load is
// the applied load of the first step past its point. Stops once max r has reached 1 and lambda
// ln 4, or at the scene's own stop.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "crush/fracture/fracture.h"
#include "crush/scene/simulation.h"
#include "crush/scene/units.h"
#include "scene_args.h"

using namespace crush;

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

struct Row {
  double load_N = 0.0;
  double displacement_m = 0.0;
  double max_ratio = 0.0;
  double median_ratio = 0.0;
  double p99_ratio = 0.0;
  double lambda = 0.0;          // -ln P(no grain broken) with drawn Pf
  double expected_broken = 0.0;  // sum_i P(grain i broken), ignoring what breaking changes
};

double quantile(std::vector<double> values, double q) {
  if (values.empty())
    return 0.0;
  const auto k = static_cast<std::size_t>(q * static_cast<double>(values.size() - 1));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  return values[k];
}

void print_number(const char* name, double value) {
  if (std::isfinite(value))
    std::printf(", \"%s\": %.6g", name, value);
  else
    std::printf(", \"%s\": null", name);
}

}  // namespace

int main(int argc, char** argv) {
  const std::optional<bench::SceneArgs> args = bench::scene_args(
      argc, argv, "strength_margin SCENE [realizations=1] [report_every_N=500]", 1);
  if (!args)
    return 2;
  const double report_every = argc > 3 ? std::atof(argv[3]) : 500.0;
  if (!(report_every >= 0.0)) {
    std::fprintf(stderr, "report_every_N: must be >= 0\n");
    return 2;
  }
  const scene::SceneSpec* spec = &args->spec;
  if (!spec->fracture) {
    std::fprintf(stderr, "%s: has no fracture block, so no strengths to compare with\n", argv[1]);
    return 2;
  }
  const fracture::FractureSettings strength = scene::fracture_settings(*spec);
  const double log_survival = -std::log1p(-strength.failure_probability);  // -ln(1 - Pf)
  const double m = strength.weibull_modulus;

  std::printf("[\n");
  for (int r = 0; r < args->realizations; ++r) {
    scene::SceneSpec scene = bench::realization(*spec, r);
    scene.fracture.reset();  // nothing breaks: the unbroken bed's trajectory
    const auto start = std::chrono::steady_clock::now();
    const std::unique_ptr<scene::Simulation> created = bench::simulation_or_report(scene);
    if (!created)
      return 2;
    scene::Simulation& simulation = *created;
    std::vector<double> largest;  // R_i, by body index (no body is added or removed)
    std::vector<Row> rows;
    // The applied load at the first step where max R reaches 1 and lambda its three targets.
    double fixed_break = std::nan(""), quartiles[3] = {std::nan(""), std::nan(""), std::nan("")};
    const double targets[3] = {std::log(4.0 / 3.0), std::log(2.0), std::log(4.0)};
    double next_report = 0.0;
    double last_log = 0.0;
    while (simulation.phase() != scene::Phase::kDone) {
      Result<scene::Phase> phase = simulation.advance();
      if (!phase) {
        std::fprintf(stderr, "realization %d: %s\n", r, phase.error().message.c_str());
        return 1;
      }
      if (*phase != scene::Phase::kLoading)
        continue;
      const dynamics::World& world = simulation.world();
      const std::vector<fracture::Mat3> stresses =
          fracture::grain_stresses(world, strength.branch_vector);
      largest.resize(stresses.size(), 0.0);
      for (std::size_t i = 0; i < stresses.size(); ++i) {
        const fracture::Strengths s = fracture::strengths(
            strength, world.bodies()[i].shape->diameter, strength.failure_probability);
        const double ratio =
            fracture::failure_ratio(fracture::principal_stresses(stresses[i]).values, s);
        largest[i] = std::max(largest[i], ratio);
      }
      const double load = simulation.current_load();
      const double max_ratio = *std::max_element(largest.begin(), largest.end());
      if (const double elapsed = seconds_since(start); elapsed - last_log > 30.0) {
        last_log = elapsed;
        std::fprintf(stderr, "  %.0f s: F %.0f N, max r %.3f\n", elapsed, load, max_ratio);
      }
      Row row;
      row.load_N = load;
      row.max_ratio = max_ratio;
      for (const double R : largest) {
        const double exponent = log_survival * std::pow(R, m);
        row.lambda += exponent;
        row.expected_broken += -std::expm1(-exponent);
      }
      for (int q = 0; q < 3; ++q) {
        if (std::isnan(quartiles[q]) && row.lambda >= targets[q])
          quartiles[q] = load;
      }
      const bool broken = max_ratio >= 1.0;
      if (broken && std::isnan(fixed_break))
        fixed_break = load;
      const bool done = broken && !std::isnan(quartiles[2]);
      if (load < next_report && !done)
        continue;
      next_report = load + report_every;
      row.displacement_m = simulation.current().plate_displacement;
      row.median_ratio = quantile(largest, 0.5);
      row.p99_ratio = quantile(largest, 0.99);
      rows.push_back(row);
      if (done)
        break;
    }
    std::printf("%s  {\"scene\": \"%s\", \"seed\": %llu, \"wall_s\": %.1f, \"grains\": %zu, "
                "\"failure_probability\": %g, \"weibull_modulus\": %g",
                r ? ",\n" : "", argv[1], static_cast<unsigned long long>(scene.seed),
                seconds_since(start), largest.size(), strength.failure_probability, m);
    print_number("fixed_pf_first_break_N", fixed_break);
    print_number("drawn_pf_first_break_quartile1_N", quartiles[0]);
    print_number("drawn_pf_first_break_median_N", quartiles[1]);
    print_number("drawn_pf_first_break_quartile3_N", quartiles[2]);
    std::printf(", \"rows\": [");
    for (std::size_t k = 0; k < rows.size(); ++k) {
      const Row& row = rows[k];
      std::printf("%s\n    {\"load_N\": %.1f, \"u_z_m\": %.5f, \"max_ratio\": %.4f, "
                  "\"p99_ratio\": %.4f, \"median_ratio\": %.4f, \"lambda\": %.4g, "
                  "\"expected_broken\": %.4g}",
                  k ? "," : "", row.load_N, row.displacement_m, row.max_ratio, row.p99_ratio,
                  row.median_ratio, row.lambda, row.expected_broken);
    }
    std::printf("]}");
    std::fflush(stdout);
  }
  std::printf("\n]\n");
  return 0;
}
