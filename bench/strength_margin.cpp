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
// lambda, the expected number of broken grains and quantiles of R against the load. Stops when
// max r reaches 1 or at the scene's own stop.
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

// The load at which `value` of the rows first reaches `target`, interpolated; NaN if never.
template <typename Value>
double load_where(const std::vector<Row>& rows, Value value, double target) {
  for (std::size_t k = 0; k < rows.size(); ++k) {
    if (value(rows[k]) < target)
      continue;
    if (k == 0)
      return rows[0].load_N;
    const double v0 = value(rows[k - 1]), v1 = value(rows[k]);
    const double t = v1 > v0 ? (target - v0) / (v1 - v0) : 1.0;
    return rows[k - 1].load_N + t * (rows[k].load_N - rows[k - 1].load_N);
  }
  return std::nan("");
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
    auto created = scene::Simulation::create(scene);
    if (!created) {
      std::fprintf(stderr, "%s\n", created.error().message.c_str());
      return 2;
    }
    scene::Simulation& simulation = **created;
    std::vector<double> largest;  // R_i, by body index (no body is added or removed)
    std::vector<Row> rows;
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
      if (load < next_report && max_ratio < 1.0)
        continue;
      next_report = load + report_every;
      Row row;
      row.load_N = load;
      row.displacement_m = simulation.current().plate_displacement;
      row.max_ratio = max_ratio;
      row.median_ratio = quantile(largest, 0.5);
      row.p99_ratio = quantile(largest, 0.99);
      for (const double R : largest) {
        const double exponent = log_survival * std::pow(R, m);
        row.lambda += exponent;
        row.expected_broken += -std::expm1(-exponent);
      }
      rows.push_back(row);
      if (max_ratio >= 1.0)
        break;
    }
    const auto lambda = [](const Row& row) { return row.lambda; };
    std::printf("%s  {\"scene\": \"%s\", \"seed\": %llu, \"wall_s\": %.1f, \"grains\": %zu, "
                "\"failure_probability\": %g, \"weibull_modulus\": %g",
                r ? ",\n" : "", argv[1], static_cast<unsigned long long>(scene.seed),
                seconds_since(start), largest.size(), strength.failure_probability, m);
    print_number("fixed_pf_first_break_N",
                 load_where(rows, [](const Row& row) { return row.max_ratio; }, 1.0));
    print_number("drawn_pf_first_break_quartile1_N", load_where(rows, lambda, std::log(4.0 / 3.0)));
    print_number("drawn_pf_first_break_median_N", load_where(rows, lambda, std::log(2.0)));
    print_number("drawn_pf_first_break_quartile3_N", load_where(rows, lambda, std::log(4.0)));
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
