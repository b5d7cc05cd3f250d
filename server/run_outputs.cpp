#include "run_outputs.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <ostream>
#include <vector>

#include "crush/analysis/analysis.h"

namespace crush::server {
namespace {

std::string path_in(const std::string& dir, const char* name) {
  return (std::filesystem::path(dir) / name).string();
}

Status write_series(const scene::Simulation& sim, const std::string& path) {
  std::ofstream f(path);
  if (!f)
    return Error::invalid_argument("cannot write " + path);
  f << "step,phase,time_s,u_z_m,h_m,force_N,fracture_area_m2,fragments,fragments_ever,"
       "kinetic_energy_J,contacts,sweeps,residual,steps_per_s,peak_force_N\n";
  f.precision(10);
  for (const scene::Progress& p : sim.series()) {
    f << p.step << ',' << scene::to_string(p.phase) << ',' << p.time << ',' << p.plate_displacement
      << ',' << p.plate_height << ',' << p.plate_force << ',' << p.fracture_area << ','
      << p.fragments << ',' << p.fragments_ever << ',' << p.kinetic_energy << ',' << p.contacts
      << ',' << p.sweeps << ',' << p.residual << ',' << p.steps_per_second << ','
      << p.plate_force_peak << '\n';
  }
  return Status::Ok();
}

// One row per fragment and snapshot, sorted by diameter, with the cumulative volume fraction
// of d/d_max.
Status write_psd(const scene::Simulation& sim, const std::string& path) {
  std::ofstream f(path);
  if (!f)
    return Error::invalid_argument("cannot write " + path);
  f << "snapshot,trigger,target,h_m,force_N,diameter_m,volume_m3,d_over_dmax,cumulative_volume_"
       "fraction\n";
  f.precision(10);
  int index = 0;
  for (const scene::PsdSnapshot& psd : sim.psd_snapshots()) {
    std::vector<std::size_t> order(psd.diameters.size());
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(),
              [&](std::size_t a, std::size_t b) { return psd.diameters[a] < psd.diameters[b]; });
    const double total = std::accumulate(psd.volumes.begin(), psd.volumes.end(), 0.0);
    const double d_max = psd.diameters.empty() ? 1.0 : psd.diameters[order.back()];
    double cumulative = 0.0;
    for (std::size_t i : order) {
      cumulative += psd.volumes[i];
      f << index << ',' << psd.trigger << ',' << psd.target << ',' << psd.at.plate_height << ','
        << psd.at.plate_force << ',' << psd.diameters[i] << ',' << psd.volumes[i] << ','
        << psd.diameters[i] / d_max << ',' << cumulative / total << '\n';
    }
    f << "\n\n";  // gnuplot data blocks
    ++index;
  }
  return Status::Ok();
}

Status write_fragments(const scene::Simulation& sim, const std::string& path) {
  std::ofstream f(path);
  if (!f)
    return Error::invalid_argument("cannot write " + path);
  f << "id,parent,generation,birth_step,birth_u_z_m,birth_force_N,volume_m3,diameter_m,"
       "failure_probability,death_step,death\n";
  f.precision(10);
  for (const fracture::FragmentRecord& r : sim.fragment_table()) {
    f << r.id << ',' << r.parent << ',' << r.generation << ',' << r.birth.step << ','
      << r.birth.plate_displacement << ',' << r.birth.plate_load << ',' << r.volume << ','
      << r.diameter << ',' << r.failure_probability << ',' << r.death_step << ','
      << fracture::to_string(r.death) << '\n';
  }
  return Status::Ok();
}

Status write_networks(const scene::Simulation& sim, const std::string& path) {
  std::ofstream f(path);
  if (!f)
    return Error::invalid_argument("cannot write " + path);
  f << "snapshot,target_load_N,grain_a,grain_b,nx,ny,nz,normal_force_N,d_a_m,d_b_m,gen_a,gen_b\n";
  f.precision(10);
  int index = 0;
  for (const scene::NetworkSnapshot& n : sim.network_snapshots()) {
    for (const auto& c : n.contacts) {
      f << index << ',' << n.target_load << ',' << c.grain_a << ',' << c.grain_b << ','
        << c.normal[0] << ',' << c.normal[1] << ',' << c.normal[2] << ',' << c.normal_force << ','
        << n.diameters[c.grain_a] << ',' << n.diameters[c.grain_b] << ','
        << n.generations[c.grain_a] << ',' << n.generations[c.grain_b] << '\n';
    }
    ++index;
  }
  return Status::Ok();
}

Status write_summary(const scene::Simulation& sim, const scene::SceneSpec& spec,
                     const std::string& path, const std::string& stop_reason) {
  std::ofstream f(path);
  if (!f)
    return Error::invalid_argument("cannot write " + path);
  const scene::Progress p = sim.current();
  f.precision(10);
  f << "{\n  \"scene\": \"" << spec.name << "\",\n  \"seed\": " << spec.seed
    << ",\n  \"stop_reason\": \"" << stop_reason
    << "\",\n  \"interrupted\": " << (stop_reason == "interrupted" ? "true" : "false")
    << ",\n  \"steps\": " << p.step << ",\n  \"time_s\": " << p.time
    << ",\n  \"u_z_m\": " << p.plate_displacement << ",\n  \"force_N\": " << p.plate_force
    << ",\n  \"fracture_area_m2\": " << p.fracture_area << ",\n  \"fragments\": " << p.fragments
    << ",\n  \"fragments_ever\": " << p.fragments_ever
    << ",\n  \"sweep_cap_steps\": " << sim.sweep_cap_steps()
    << ",\n  \"psd_snapshots\": " << sim.psd_snapshots().size()
    << ",\n  \"network_snapshots\": " << sim.network_snapshots().size() << ",\n  \"state_hash\": \""
    << std::hex << sim.state_hash() << std::dec << "\"\n}\n";
  return Status::Ok();
}

std::vector<analysis::SizeSample> sample_of(const scene::PsdSnapshot& psd) {
  std::vector<analysis::SizeSample> sample;
  for (std::size_t i = 0; i < psd.diameters.size(); ++i)
    sample.push_back({psd.diameters[i], psd.volumes[i]});
  return sample;
}

// Per PSD snapshot: number and volume densities of d/d_max on log bins, and the log-normal CDF
// fitted to the CVF (its PDF drawn beside the density); one gnuplot block per snapshot.
Status write_psd_density(const scene::Simulation& sim, const std::string& path,
                         const std::string& fits_path) {
  std::ofstream f(path);
  std::ofstream fits(fits_path);
  if (!f || !fits)
    return Error::invalid_argument("cannot write " + path);
  f << "snapshot,x_centre,number_density,volume_density,log_normal_pdf\n";
  fits << "snapshot,trigger,target,fragments,log_normal_mu,log_normal_sigma,cdf_rms,"
          "power_law_alpha,power_law_alpha_se\n";
  f.precision(10);
  fits.precision(10);
  int index = 0;
  for (const scene::PsdSnapshot& psd : sim.psd_snapshots()) {
    const auto sample = sample_of(psd);
    analysis::LogBins bins;
    bins.x_min = 1e-2;
    bins.bin_count = 20;
    Result<analysis::BinnedDensity> density = analysis::log_binned_density(sample, bins);
    Result<analysis::CumulativeVolumeFraction> cvf = analysis::cumulative_volume_fraction(sample);
    Result<analysis::LogNormalCdfFit> fit =
        cvf && cvf->x.size() >= 3
            ? analysis::fit_log_normal_cdf(cvf->x, cvf->fraction)
            : Result<analysis::LogNormalCdfFit>(Error::invalid_argument("few"));
    Result<std::vector<double>> x = analysis::normalised_diameters(sample);
    Result<analysis::PowerLawFit> tail =
        x ? analysis::fit_power_law_tail(*x, 0.2) : Result<analysis::PowerLawFit>(x.error());
    if (density) {
      for (std::size_t b = 0; b < density->centres.size(); ++b) {
        const double c = density->centres[b];
        f << index << ',' << c << ',' << density->number_density[b] << ','
          << density->volume_density[b] << ','
          << (fit ? analysis::log_normal_pdf(c, fit->parameters) : 0.0) << '\n';
      }
    }
    f << "\n\n";
    fits << index << ',' << psd.trigger << ',' << psd.target << ',' << sample.size() << ',';
    if (fit) {
      fits << fit->parameters.mu << ',' << fit->parameters.sigma << ',' << fit->residual_rms;
    } else {
      fits << ",,";
    }
    fits << ',';
    if (tail) {
      fits << tail->alpha << ',' << tail->standard_error;
    } else {
      fits << ',';
    }
    fits << '\n';
    ++index;
  }
  return Status::Ok();
}

// Per network snapshot: <f_n>*(phi) for all grain contacts and for grains of generation < 4
// (paper N1, N2), and the mean coordination number against d/d_max.
Status write_network_statistics(const scene::Simulation& sim, const std::string& anisotropy_path,
                                const std::string& coordination_path) {
  std::ofstream a(anisotropy_path);
  std::ofstream z(coordination_path);
  if (!a || !z)
    return Error::invalid_argument("cannot write " + anisotropy_path);
  a << "snapshot,load_N,phi_deg,fn_star_all,fn_star_generation_below_4\n";
  z << "snapshot,load_N,x_centre,grains,mean_coordination,sd\n";
  int index = 0;
  for (const scene::NetworkSnapshot& n : sim.network_snapshots()) {
    std::vector<analysis::PairForce> pairs;
    for (const auto& c : n.contacts) {
      analysis::PairForce p;
      p.grain_a = std::min(c.grain_a, c.grain_b);
      p.grain_b = std::max(c.grain_a, c.grain_b);
      p.normal = analysis::Vec3(c.normal[0], c.normal[1], c.normal[2]);
      p.normal_force = c.normal_force;
      p.point_count = 1;
      pairs.push_back(p);
    }
    auto all = analysis::normal_force_by_zenith(pairs, 18);
    auto young_pairs = analysis::pairs_below_generation(pairs, n.generations, 4);
    auto young = young_pairs ? analysis::normal_force_by_zenith(*young_pairs, 18)
                             : Result<std::vector<analysis::AngularBin>>(young_pairs.error());
    if (all) {
      for (std::size_t b = 0; b < all->size(); ++b) {
        a << index << ',' << n.target_load << ',' << (*all)[b].phi_centre << ','
          << (*all)[b].normalised << ',' << (young ? (*young)[b].normalised : 0.0) << '\n';
      }
    }
    a << "\n\n";
    auto coordination = analysis::coordination_numbers(pairs, static_cast<int>(n.diameters.size()));
    if (coordination) {
      if (auto bins = analysis::coordination_by_size(*coordination, n.diameters, 10); bins) {
        for (const auto& bin : *bins) {
          if (bin.count == 0)
            continue;
          z << index << ',' << n.target_load << ',' << bin.x_centre << ',' << bin.count << ','
            << bin.mean << ',' << bin.standard_deviation << '\n';
        }
      }
    }
    z << "\n\n";
    ++index;
  }
  return Status::Ok();
}

bool have_gnuplot() {
  return std::system("command -v gnuplot >/dev/null 2>&1") == 0;
}

void plot(const std::string& dir, bool sim_has_networks, std::ostream& log) {
  const std::string script = path_in(dir, "plots.gp");
  std::ofstream gp(script);
  gp << "set terminal pngcairo size 900,600 noenhanced\n"
        "set datafile separator ','\n"
        "set key autotitle columnhead\n"
        "set output '"
     << path_in(dir, "force_area.png")
     << "'\n"
        "set xlabel 'plate displacement u_z [cm]'\n"
        "set ylabel 'top plate force F [kN]'\n"
        "set y2label 'fracture area A [cm^2]'\n"
        "set y2tics\nset ytics nomirror\nset grid\n"
        "plot '"
     << path_in(dir, "series.csv")
     << "' using ($4*100):($15/1000) with lines title 'F (peak per sample)', "
        "'' using ($4*100):($7*1e4) axes x1y2 with lines title 'A'\n"
        "unset y2label\nunset y2tics\n"
        "set output '"
     << path_in(dir, "psd.png")
     << "'\n"
        "set logscale x\nset xlabel 'd / d_max'\nset ylabel 'cumulative volume fraction'\n"
        "set yrange [0:1.05]\n"
        "stats '"
     << path_in(dir, "psd.csv")
     << "' using 1 nooutput\n"
        "plot for [i=0:STATS_blocks-1] '"
     << path_in(dir, "psd.csv")
     << "' index i using 8:9 "
        "with steps title sprintf('snapshot %d', i)\n"
        "set output '"
     << path_in(dir, "psd_density.png")
     << "'\n"
        "set logscale y\nset yrange [*:*]\nset xlabel 'd / d_max'\n"
        "set ylabel 'volume density (points) and fitted log-normal PDF (lines)'\n"
        "stats '"
     << path_in(dir, "psd_density.csv")
     << "' using 1 nooutput\n"
        "plot for [i=0:STATS_blocks-1] '"
     << path_in(dir, "psd_density.csv")
     << "' index i "
        "using 2:($4>0?$4:1/0) with points title sprintf('snapshot %d', i), "
        "for [i=0:STATS_blocks-1] '' index i using 2:($5>0?$5:1/0) with lines notitle\n"
        "unset logscale\n";
  if (sim_has_networks) {
    gp << "set output '" << path_in(dir, "anisotropy.png")
       << "'\n"
          "set xlabel 'zenith angle phi [deg]'\nset ylabel '<f_n>*(phi)'\nset yrange [0:1.05]\n"
          "stats '"
       << path_in(dir, "anisotropy.csv")
       << "' using 1 nooutput\n"
          "plot for [i=0:STATS_blocks-1] '"
       << path_in(dir, "anisotropy.csv")
       << "' index i "
          "using 3:4 with linespoints title sprintf('all, snapshot %d', i), "
          "for [i=0:STATS_blocks-1] '' index i using 3:5 with lines dt 2 "
          "title sprintf('generation < 4, snapshot %d', i)\n"
          "set output '"
       << path_in(dir, "coordination.png")
       << "'\n"
          "set xlabel 'd / d_max'\nset ylabel 'mean coordination number z'\nset logscale y\n"
          "set yrange [*:*]\n"
          "plot for [i=0:STATS_blocks-1] '"
       << path_in(dir, "coordination.csv")
       << "' index i "
          "using 3:($5>0?$5:1/0) with linespoints title sprintf('snapshot %d', i)\n";
  }
  gp.close();
  const std::string command = "gnuplot '" + script + "' 2>" + path_in(dir, "plots.log");
  if (std::system(command.c_str()) != 0) {
    log << "plots: gnuplot failed, see " << path_in(dir, "plots.log") << '\n';
  }
}

}  // namespace

Status write_run_outputs(const scene::Simulation& sim, const scene::SceneSpec& spec,
                         const std::string& dir, bool plots, std::ostream& log,
                         const std::string& stop_reason) {
  if (Status s = write_series(sim, path_in(dir, "series.csv")); !s)
    return s;
  if (Status s = write_psd(sim, path_in(dir, "psd.csv")); !s)
    return s;
  if (spec.outputs.fragment_table) {
    if (Status s = write_fragments(sim, path_in(dir, "fragments.csv")); !s)
      return s;
  }
  if (Status s = write_networks(sim, path_in(dir, "networks.csv")); !s)
    return s;
  if (Status s =
          write_psd_density(sim, path_in(dir, "psd_density.csv"), path_in(dir, "psd_fits.csv"));
      !s) {
    return s;
  }
  if (Status s = write_network_statistics(sim, path_in(dir, "anisotropy.csv"),
                                          path_in(dir, "coordination.csv"));
      !s) {
    return s;
  }
  if (Status s = write_summary(sim, spec, path_in(dir, "summary.json"), stop_reason); !s)
    return s;
  if (plots) {
    if (have_gnuplot()) {
      plot(dir, !sim.network_snapshots().empty(), log);
    } else {
      log << "plots: gnuplot not installed (deploy/bootstrap.sh installs gnuplot-nox)\n";
    }
  }
  return Status::Ok();
}

}  // namespace crush::server
