// Critical strength against size (the paper's first figure): near-spherical grains of
// d = 2, 3, 4, 5, 6 cm, `realizations` each (default 10), paper parameters, quasi-static
// uniaxial compression until the first split. Prints a table in SI-derived units and the
// log-log fits sigma^c = A d^p, F^c = B d^q (d in cm).
//   ./build/bench/bench/critical_strength_study [realizations] [branch vector]
// with the branch vector of the grain stress centre-to-centre (default, the paper's reading) or
// centroid-to-contact (Love-Weber).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "support/uniaxial_compression.h"

namespace {

constexpr double kStressToMPa = 612.5e-6;    // rho_c a_c l_c in MPa
constexpr double kForceTokN = 0.3828125e-3;  // rho_c l_c^3 a_c in kN
constexpr double kLengthToCm = 2.5;          // l_c in cm

struct Fit {
  double slope, prefactor;
};

Fit fit_power_law(const std::vector<double>& x, const std::vector<double>& y) {
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    mx += std::log(x[i]);
    my += std::log(y[i]);
  }
  mx /= static_cast<double>(x.size());
  my /= static_cast<double>(x.size());
  double sxy = 0, sxx = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxy += (std::log(x[i]) - mx) * (std::log(y[i]) - my);
    sxx += (std::log(x[i]) - mx) * (std::log(x[i]) - mx);
  }
  const double slope = sxy / sxx;
  return {slope, std::exp(my - slope * mx)};
}

}  // namespace

int main(int argc, char** argv) {
  const int realizations = argc > 1 ? std::atoi(argv[1]) : 10;
  if (realizations < 1 || realizations > 1000) {
    std::fprintf(stderr, "realizations: must be in [1, 1000]\n");
    return 2;
  }
  crush::fracture::FractureSettings fracture_settings;
  if (argc > 2) {
    const std::string convention = argv[2];
    if (convention == "centroid-to-contact") {
      fracture_settings.branch_vector = crush::fracture::BranchVector::kCentroidToContact;
    } else if (convention == "centre-to-centre") {
      fracture_settings.branch_vector = crush::fracture::BranchVector::kCentreToCentre;
    } else {
      std::fprintf(stderr, "branch vector: centre-to-centre or centroid-to-contact\n");
      return 2;
    }
  }
  std::printf("branch vector: %s\n\n", crush::fracture::to_string(fracture_settings.branch_vector));
  const auto start = std::chrono::steady_clock::now();
  std::vector<double> d_all, sigma_all, force_all;
  std::printf("| d nominal [cm] | d mean [cm] | sigma_zz^c [MPa] (sd) | F^c [kN] (sd) | modes |\n");
  std::printf("| --- | --- | --- | --- | --- |\n");
  for (const double d_cm : {2.0, 3.0, 4.0, 5.0, 6.0}) {
    const double a = 0.5 * d_cm / kLengthToCm;
    std::vector<double> d, sigma, force;
    int shear = 0, compression = 0, tension = 0;
    for (int r = 1; r <= realizations; ++r) {
      const auto first = crush::testing::compress_until_first_break(
          {a, a, a, 20}, 100 * static_cast<std::uint64_t>(r) + 7, fracture_settings);
      if (!first.broke) {
        std::fprintf(stderr, "d %.0f cm realization %d did not break\n", d_cm, r);
        return 1;
      }
      d.push_back(first.diameter * kLengthToCm);
      sigma.push_back(-first.sigma_zz * kStressToMPa);
      force.push_back(first.plate_force * kForceTokN);
      shear += first.mode == crush::fracture::FailureMode::kShear;
      compression += first.mode == crush::fracture::FailureMode::kCompression;
      tension += first.mode == crush::fracture::FailureMode::kTension;
    }
    auto mean = [](const std::vector<double>& v) {
      double s = 0;
      for (double x : v)
        s += x;
      return s / static_cast<double>(v.size());
    };
    auto sd = [&](const std::vector<double>& v) {
      const double m = mean(v);
      double s = 0;
      for (double x : v)
        s += (x - m) * (x - m);
      return std::sqrt(s / static_cast<double>(v.size()));
    };
    std::printf(
        "| %.0f | %.3f | %.2f (%.2f) | %.3f (%.3f) | shear %d, compression %d, tension %d |\n",
        d_cm, mean(d), mean(sigma), sd(sigma), mean(force), sd(force), shear, compression, tension);
    d_all.insert(d_all.end(), d.begin(), d.end());
    sigma_all.insert(sigma_all.end(), sigma.begin(), sigma.end());
    force_all.insert(force_all.end(), force.begin(), force.end());
  }
  const Fit stress_fit = fit_power_law(d_all, sigma_all);
  const Fit force_fit = fit_power_law(d_all, force_all);
  std::printf("\nsigma^c = %.1f d^%.3f MPa (paper: 98 / d); F^c = %.2f d^%.3f kN (paper: 2.0 d)\n",
              stress_fit.prefactor, stress_fit.slope, force_fit.prefactor, force_fit.slope);
  double log_stress_prefactor = 0.0, log_force_prefactor = 0.0;
  for (std::size_t i = 0; i < d_all.size(); ++i) {
    log_stress_prefactor += std::log(sigma_all[i] * d_all[i]);
    log_force_prefactor += std::log(force_all[i] / d_all[i]);
  }
  const double runs = static_cast<double>(d_all.size());
  std::printf("at the paper's slopes: sigma^c = %.1f / d MPa, F^c = %.2f d kN (geometric means)\n",
              std::exp(log_stress_prefactor / runs), std::exp(log_force_prefactor / runs));
  std::printf("wall clock: %.1f s for %d runs\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
              5 * realizations);
  return 0;
}
