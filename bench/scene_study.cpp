// A study of many realizations of one scene, reduced the way the paper reduces its runs:
// per PSD snapshot target, the mean cumulative volume fraction of d / d_max over realizations
// with a log-normal CDF fit and the power-law exponent of the density tail above 0.2 d_max;
// across height snapshots, the data-collapse exponent gamma (x rescaled by h^-gamma); for
// network snapshots, the exponential slope of the coordination number against d / d_max.
//   ./build/dev/bench/scene_study SCENE [realizations]
// Each realization, as it ends, prints its steps, its steps at the sweep cap and its pieces on
// stderr.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <vector>

#include "crush/analysis/analysis.h"
#include "scene_args.h"
#include "crush/scene/simulation.h"

using namespace crush;

int main(int argc, char** argv) {
  const std::optional<bench::SceneArgs> args =
      bench::scene_args(argc, argv, "scene_study SCENE [realizations]", 10);
  if (!args)
    return 2;
  const int realizations = args->realizations;
  const scene::SceneSpec* spec = &args->spec;
  const auto start = std::chrono::steady_clock::now();
  const auto grid = analysis::geometric_grid(1e-3, 1.0, 120).value();
  struct Target {
    std::string trigger;
    double target;
    double mean_height = 0;
    std::vector<std::vector<double>> curves;  // CVF of d / d0 (d0: the initial largest grain)
    std::vector<double> pooled_x;             // d / d_max of every fragment
    std::vector<analysis::CollapseSnapshot> collapse;  // the sizes themselves, for gamma
  };
  std::map<std::pair<std::string, double>, Target> targets;
  std::vector<double> coordination_slopes;
  double total_steps = 0;
  for (int r = 0; r < realizations; ++r) {
    const scene::SceneSpec scene = bench::realization(*spec, r);
    const std::unique_ptr<scene::Simulation> simulation = bench::simulation_or_report(scene);
    if (!simulation)
      return 2;
    double d0 = 0.0;
    for (const auto& body : simulation->world().bodies()) {
      d0 = std::max(d0, body.shape->diameter * 0.025);
    }
    auto summary = simulation->run();
    if (!summary) {
      std::fprintf(stderr, "realization %d: %s\n", r, summary.error().message.c_str());
      return 1;
    }
    total_steps += static_cast<double>(summary->final_state.step);
    // Per realization, as it ends, so that a long study shows where it is (issue 9 asks for the
    // steps that ended at the sweep cap, run by run).
    std::fprintf(stderr, "realization %d (seed %llu): %lld steps, %lld at the sweep cap, %d pieces\n",
                 r, static_cast<unsigned long long>(scene.seed),
                 static_cast<long long>(summary->final_state.step),
                 static_cast<long long>(simulation->sweep_cap_steps()),
                 summary->final_state.fragments);
    for (const scene::PsdSnapshot& psd : simulation->psd_snapshots()) {
      std::vector<analysis::SizeSample> sample;
      for (std::size_t i = 0; i < psd.diameters.size(); ++i)
        sample.push_back({psd.diameters[i], psd.volumes[i]});
      auto cvf = analysis::cumulative_volume_fraction(sample, d0);
      auto x = analysis::normalised_diameters(sample);
      if (!cvf || !x)
        continue;
      Target& t = targets[{psd.trigger, psd.target}];
      t.trigger = psd.trigger;
      t.target = psd.target;
      t.mean_height += psd.at.plate_height / realizations;
      t.curves.push_back(analysis::resample_cvf(cvf->x, cvf->fraction, grid).value());
      t.pooled_x.insert(t.pooled_x.end(), x->begin(), x->end());
      t.collapse.push_back({r, psd.at.plate_height, sample});
    }
    for (const scene::NetworkSnapshot& network : simulation->network_snapshots()) {
      std::vector<analysis::PairForce> pairs;
      for (const auto& c : network.contacts) {
        analysis::PairForce p;
        p.grain_a = std::min(c.grain_a, c.grain_b);
        p.grain_b = std::max(c.grain_a, c.grain_b);
        p.normal_force = c.normal_force;
        pairs.push_back(p);
      }
      auto z = analysis::coordination_numbers(pairs, static_cast<int>(network.diameters.size()));
      if (!z)
        continue;
      auto bins = analysis::coordination_by_size(*z, network.diameters, 10);
      if (!bins)
        continue;
      auto fit = analysis::fit_size_bins_exponential(*bins, 0.1, 1.0);
      if (fit)
        coordination_slopes.push_back(fit->rate);
    }
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("scene %s, %d realizations, %.0f steps in all, %.1f s wall clock\n\n", argv[1],
              realizations, total_steps, seconds);
  std::printf(
      "| snapshot | mean h [cm] | fragments (all runs) | log-normal CDF of d/d0: mu, sigma (rms) | "
      "power law alpha above 0.2 d_max (se) |\n");
  std::printf("| --- | --- | --- | --- | --- |\n");
  std::vector<std::vector<analysis::CollapseSnapshot>> collapse;
  for (const auto& [key, t] : targets) {
    auto mean = analysis::pointwise_statistics(t.curves).value().mean;
    auto lognormal = analysis::fit_log_normal_cdf(grid, mean);
    auto tail = analysis::fit_power_law_tail(t.pooled_x, 0.2);
    std::printf("| %s %.4g | %.2f | %zu | ", t.trigger.c_str(), t.target, 100 * t.mean_height,
                t.pooled_x.size());
    if (lognormal) {
      std::printf("%.3f, %.3f (%.3f) | ", lognormal->parameters.mu, lognormal->parameters.sigma,
                  lognormal->residual_rms);
    } else {
      std::printf("- | ");
    }
    if (tail) {
      std::printf("%.2f (%.2f) |\n", tail->alpha, tail->standard_error);
    } else {
      std::printf("- |\n");
    }
    if (t.trigger == "height")
      collapse.push_back(t.collapse);
  }
  if (collapse.size() >= 2) {
    auto gamma = analysis::measure_collapse(collapse, realizations);
    if (gamma) {
      std::printf("\ndata collapse: gamma = %.3f (paper: 0.7); per realization %.3f (sd %.3f, %d "
                  "realizations)\n",
                  gamma->pooled.gamma, gamma->gamma_mean, gamma->gamma_sd,
                  gamma->realizations_fitted);
    } else {
      std::printf("\ndata collapse: %s\n", gamma.error().message.c_str());
    }
  }
  if (!coordination_slopes.empty()) {
    double mean = 0;
    for (double c : coordination_slopes)
      mean += c / static_cast<double>(coordination_slopes.size());
    std::printf("\ncoordination z(d/d_max): exponential slope %.2f (mean of %zu snapshots)\n", mean,
                coordination_slopes.size());
  }
  return 0;
}
