#include "run_outputs.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <optional>
#include <ostream>
#include <spawn.h>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

#include "crush/analysis/analysis.h"
#include "crush/scene/run_report.h"

namespace crush::server {
namespace {

std::string path_in(const std::string& dir, const char* name) {
  return (std::filesystem::path(dir) / name).string();
}

// A force as reported: -0 (no contact, F = -0 * wall force) reads as 0.
double reported_force(double newtons) {
  return newtons + 0.0;
}

Status write_series(const scene::Simulation& sim, const std::string& path) {
  std::ofstream f(path);
  if (!f)
    return Error::invalid_argument("cannot write " + path);
  f << "step,phase,time_s,u_z_m,h_m,force_N,fracture_area_m2,fragments,fragments_ever,"
       "kinetic_energy_J,contacts,sweeps,residual,steps_per_s,peak_force_N,inertial_number,"
       "applied_load_N,stop_reason\n";
  f.precision(10);
  for (const scene::Progress& p : sim.series()) {
    f << p.step << ',' << scene::to_string(p.phase) << ',' << p.time << ',' << p.plate_displacement
      << ',' << p.plate_height << ',' << p.plate_force << ',' << p.fracture_area << ','
      << p.fragments << ',' << p.fragments_ever << ',' << p.kinetic_energy << ',' << p.contacts
      << ',' << p.sweeps << ',' << p.residual << ',' << p.steps_per_second << ','
      << p.plate_force_peak << ',';
    if (!std::isnan(p.inertial_number))  // undefined (before loading, no force): an empty cell
      f << p.inertial_number;
    f << ',';
    if (!std::isnan(p.applied_load))  // displacement control, before loading: an empty cell
      f << p.applied_load;
    f << ',' << p.stop_reason << '\n';
  }
  return Status::Ok();
}

// One row per fragment and snapshot, sorted by diameter, with the cumulative volume fraction
// of d/d_max.
Status write_psd(const scene::Simulation& sim, const std::string& path) {
  std::ofstream f(path);
  if (!f)
    return Error::invalid_argument("cannot write " + path);
  f << "snapshot,trigger,target,step,h_m,force_N,diameter_m,volume_m3,d_over_dmax,"
       "cumulative_volume_fraction\n";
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
      f << index << ',' << psd.trigger << ',' << psd.target << ',' << psd.at.step << ','
        << psd.at.plate_height << ',' << reported_force(psd.at.plate_force) << ','
        << psd.diameters[i] << ',' << psd.volumes[i] << ',' << psd.diameters[i] / d_max << ','
        << cumulative / total << '\n';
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

// summary.json, written by a JSON library (so any scene name or message is escaped as JSON
// requires), keys in the order below.
Status write_summary(const scene::Simulation& sim, const scene::SceneSpec& spec,
                     const std::string& path, const std::string& stop_reason,
                     const std::vector<std::string>& warnings) {
  using Json = nlohmann::ordered_json;
  const scene::Progress p = sim.current();
  Json summary;
  summary["scene"] = spec.name;
  summary["seed"] = spec.seed;
  summary["stop_reason"] = stop_reason;
  summary["interrupted"] = stop_reason == "interrupted";
  summary["steps"] = p.step;
  summary["time_s"] = p.time;
  summary["u_z_m"] = p.plate_displacement;
  summary["h_m"] = p.plate_height;
  summary["force_N"] = reported_force(p.plate_force);
  summary["fracture_area_m2"] = p.fracture_area;
  summary["fragments"] = p.fragments;
  summary["fragments_ever"] = p.fragments_ever;
  summary["sweep_cap_steps"] = sim.sweep_cap_steps();
  summary["stages"] = scene::describe(sim.stage_plan());
  summary["warnings"] = warnings;
  summary["psd_snapshots"] = Json::array();
  for (const scene::PsdSnapshot& psd : sim.psd_snapshots()) {
    summary["psd_snapshots"].push_back({{"trigger", psd.trigger},
                                        {"target", psd.target},
                                        {"step", psd.at.step},
                                        {"h_m", psd.at.plate_height},
                                        {"force_N", reported_force(psd.at.plate_force)},
                                        {"fragments", psd.diameters.size()}});
  }
  summary["network_snapshots"] = Json::array();
  for (const scene::NetworkSnapshot& network : sim.network_snapshots()) {
    summary["network_snapshots"].push_back({{"target_load_N", network.target_load},
                                            {"step", network.at.step},
                                            {"h_m", network.at.plate_height},
                                            {"force_N", reported_force(network.at.plate_force)},
                                            {"contacts", network.contacts.size()}});
  }
  std::ostringstream hash;
  hash << std::hex << sim.state_hash();
  summary["state_hash"] = hash.str();
  std::ofstream f(path);
  // Invalid UTF-8 (not from a parsed scene file, but possible in a SceneSpec) is replaced, not
  // thrown.
  f << summary.dump(2, ' ', false, Json::error_handler_t::replace) << '\n';
  f.close();
  if (!f)
    return Error::invalid_argument("cannot write " + path);
  return Status::Ok();
}

std::vector<analysis::SizeSample> sample_of(const scene::PsdSnapshot& psd) {
  std::vector<analysis::SizeSample> sample;
  for (std::size_t i = 0; i < psd.diameters.size(); ++i)
    sample.push_back({psd.diameters[i], psd.volumes[i]});
  return sample;
}

std::string number_text(double value) {
  std::ostringstream text;
  text << value;
  return text.str();
}

// "h 0.036 m" or "F 20000 N": what a snapshot was asked for.
std::string target_label(const scene::PsdSnapshot& psd) {
  return psd.trigger == "height" ? "h " + number_text(psd.target) + " m"
                                 : "F " + number_text(psd.target) + " N";
}

// Every PSD snapshot measured by the one recipe (analysis/psd_recipe.h) that the service uses
// for a job, so a local run and GetDistribution of the same snapshot agree. A snapshot that
// cannot be measured (no fragments) is nullopt, and a warning says why.
using Measurements = std::vector<std::optional<analysis::PsdMeasurement>>;
Measurements measure_snapshots(const scene::Simulation& sim, std::vector<std::string>& warnings) {
  Measurements measurements;
  for (const scene::PsdSnapshot& psd : sim.psd_snapshots()) {
    const std::vector<std::vector<analysis::SizeSample>> one{sample_of(psd)};
    Result<analysis::PsdMeasurement> m = analysis::measure_psd(one);
    const std::string where = "PSD snapshot at " + target_label(psd) + ": ";
    if (!m) {
      warnings.push_back(where + m.error().message);
      measurements.emplace_back();
      continue;
    }
    for (const std::string& warning : analysis::fit_warnings(*m))
      warnings.push_back(where + warning);
    measurements.push_back(std::move(*m));
  }
  return measurements;
}

// Per PSD snapshot: number and volume densities of d/d_max on log bins with the fitted
// log-normal PDF beside them (one gnuplot block per snapshot), and the fits with the fragments
// in their ranges.
Status write_psd_density(const scene::Simulation& sim, const Measurements& measurements,
                         const std::string& path, const std::string& fits_path) {
  std::ofstream f(path);
  std::ofstream fits(fits_path);
  if (!f || !fits)
    return Error::invalid_argument("cannot write " + path);
  f << "snapshot,x_centre,number_density,volume_density,log_normal_pdf\n";
  fits << "snapshot,trigger,target,step,h_m,force_N,fragments,log_normal_mu,log_normal_sigma,"
          "cdf_rms,log_normal_fragments,log_normal_meaningful,power_law_alpha,power_law_alpha_se,"
          "power_law_fragments,power_law_meaningful\n";
  f.precision(10);
  fits.precision(10);
  for (std::size_t index = 0; index < measurements.size(); ++index) {
    const scene::PsdSnapshot& psd = sim.psd_snapshots()[index];
    if (!measurements[index]) {
      f << "\n\n";
      fits << index << ',' << psd.trigger << ',' << psd.target << ',' << psd.at.step << ','
           << psd.at.plate_height << ',' << reported_force(psd.at.plate_force)
           << ",0,,,,0,0,,,0,0\n";
      continue;
    }
    const analysis::PsdMeasurement& m = *measurements[index];
    if (m.density) {
      for (std::size_t b = 0; b < m.density->centres.size(); ++b) {
        const double c = m.density->centres[b];
        f << index << ',' << c << ',' << m.density->number_density[b] << ','
          << m.density->volume_density[b] << ','
          << (m.log_normal ? analysis::log_normal_pdf(c, m.log_normal->parameters) : 0.0) << '\n';
      }
    }
    f << "\n\n";
    fits << index << ',' << psd.trigger << ',' << psd.target << ',' << psd.at.step << ','
         << psd.at.plate_height << ',' << reported_force(psd.at.plate_force) << ',' << m.fragments
         << ',';
    if (m.log_normal) {
      fits << m.log_normal->parameters.mu << ',' << m.log_normal->parameters.sigma << ','
           << m.log_normal->residual_rms;
    } else {
      fits << ",,";
    }
    fits << ',' << m.log_normal_fragments << ',' << (m.log_normal_meaningful ? 1 : 0) << ',';
    if (m.power_law) {
      fits << m.power_law->alpha << ',' << m.power_law->standard_error;
    } else {
      fits << ',';
    }
    fits << ',' << m.power_law_fragments << ',' << (m.power_law_meaningful ? 1 : 0) << '\n';
  }
  return Status::Ok();
}

// Per network snapshot, by the one recipe (analysis/network_recipe.h) the service uses for a
// job: <f_n>*(phi) for all grain pairs and for grains of generation < 4 (paper N1, N2), and the
// mean coordination number against d/d_max with its exponential fit.
Status write_network_statistics(const scene::Simulation& sim, const std::string& anisotropy_path,
                                const std::string& coordination_path,
                                std::vector<std::string>& warnings) {
  std::ofstream a(anisotropy_path);
  std::ofstream z(coordination_path);
  if (!a || !z)
    return Error::invalid_argument("cannot write " + anisotropy_path);
  a << "snapshot,load_N,phi_deg,fn_star_all,fn_star_generation_below_4\n";
  z << "snapshot,load_N,x_centre,grains,mean_coordination,sd,fit_amplitude,fit_rate\n";
  int index = 0;
  for (const scene::NetworkSnapshot& n : sim.network_snapshots()) {
    std::vector<analysis::PointForce> points;
    for (const auto& c : n.contacts) {
      points.push_back({c.grain_a, c.grain_b, analysis::Vec3(c.normal[0], c.normal[1], c.normal[2]),
                        c.normal_force});
    }
    const std::vector<analysis::NetworkSample> one{
        {analysis::pairs_of_points(points), n.diameters, n.generations}};
    Result<analysis::NetworkMeasurement> m = analysis::measure_network(one);
    if (!m) {
      warnings.push_back("network snapshot at F " + number_text(n.target_load) +
                         " N: " + m.error().message);
    } else {
      for (std::size_t b = 0; b < m->phi_centre.size(); ++b) {
        a << index << ',' << n.target_load << ',' << m->phi_centre[b] << ',' << m->fn_star_all[b]
          << ',' << m->fn_star_young[b] << '\n';
      }
      for (const analysis::SizeBin& bin : m->coordination) {
        if (bin.count == 0)
          continue;
        z << index << ',' << n.target_load << ',' << bin.x_centre << ',' << bin.count << ','
          << bin.mean << ',' << bin.standard_deviation << ',';
        if (m->coordination_fit)
          z << m->coordination_fit->amplitude << ',' << m->coordination_fit->rate;
        else
          z << ',';
        z << '\n';
      }
    }
    a << "\n\n";
    z << "\n\n";
    ++index;
  }
  return Status::Ok();
}

bool have_gnuplot() {
  return std::system("command -v gnuplot >/dev/null 2>&1") == 0;
}

// A gnuplot single-quoted string, in which '' stands for one quote.
std::string quoted(const std::string& text) {
  std::string out = "'";
  for (char c : text)
    out += c == '\'' ? std::string("''") : std::string(1, c);
  return out + "'";
}

// The legend of a snapshot: what it was asked for, and where it was actually taken.
std::string snapshot_title(const scene::Progress& at, const std::string& asked) {
  std::ostringstream text;
  text.precision(4);
  text << asked << " (taken at h " << at.plate_height << " m, F "
       << reported_force(at.plate_force) / 1000.0 << " kN, step " << at.step << ")";
  return text.str();
}

// The plot script. It names its files relative to the output directory, which is gnuplot's
// working directory (run_gnuplot), so no path is ever spliced into it.
// The scene's name as a plot title: at most 80 characters.
std::string plot_title(const scene::SceneSpec& spec) {
  const std::string name = spec.name.empty() ? "unnamed scene" : spec.name;
  return name.size() <= 80 ? name : name.substr(0, 77) + "...";
}

// The CDF of one snapshot as a gnuplot datablock drawn `with steps`: it rises from 0 at the
// smallest d/d_max by each fragment's volume fraction and runs on at 1 to x_right.
void cdf_datablock(std::ostream& gp, const std::string& name, const scene::PsdSnapshot& psd,
                   double x_right) {
  const Result<analysis::CumulativeVolumeFraction> cvf =
      analysis::cumulative_volume_fraction(sample_of(psd));
  gp << name << " << EOD\n";
  if (cvf) {
    gp << cvf->x.front() << ' ' << 0.0 << '\n';
    for (std::size_t i = 0; i < cvf->x.size(); ++i)
      gp << cvf->x[i] << ' ' << cvf->fraction[i] << '\n';
    gp << x_right << ' ' << 1.0 << '\n';
  }
  gp << "EOD\n";
}

// The plot script. It names its files relative to the output directory, which is gnuplot's
// working directory (run_gnuplot), so no path is ever spliced into it.
std::string plot_script(const scene::Simulation& sim, const scene::SceneSpec& spec,
                        const Measurements& measurements) {
  const std::string title = quoted(plot_title(spec));
  std::ostringstream gp;
  gp.precision(10);
  gp << "set terminal pngcairo size 900,600 noenhanced\n"
        "set datafile separator ','\n"
        "set grid\n"
        "set output 'force_area.png'\n"
     << "set title " << title << "\n"
     << "set key top left\n"
        "set xlabel 'plate displacement u_z [cm]'\n"
        "set ylabel 'top plate force F [kN] (peak per sample)'\n"
        "set y2label 'fracture area A [cm^2]'\n"
        "set y2tics\nset ytics nomirror\n"
        "plot 'series.csv' skip 1 using ($4*100):($15/1000) with lines title 'F', "
        "'' skip 1 using ($4*100):($7*1e4) axes x1y2 with lines title 'A'\n"
        "unset y2label\nunset y2tics\nset ytics mirror\n";
  const auto& snapshots = sim.psd_snapshots();
  if (!snapshots.empty()) {
    // x runs over the data: from the smallest d/d_max of any snapshot to 1.
    double x_low = 1.0;
    for (const scene::PsdSnapshot& psd : snapshots) {
      if (psd.diameters.empty())
        continue;
      const auto [smallest, largest] =
          std::minmax_element(psd.diameters.begin(), psd.diameters.end());
      x_low = std::min(x_low, *smallest / *largest);
    }
    const bool log_x = 1.0 / x_low > 10.0;  // a log axis only where sizes span a decade
    const double x_left = log_x ? x_low / 1.5 : std::max(0.0, x_low - 0.05 * (1.0 - x_low) - 0.01);
    const double x_right = log_x ? 1.2 : 1.01;
    for (std::size_t i = 0; i < snapshots.size(); ++i)
      cdf_datablock(gp, "$cdf" + std::to_string(i), snapshots[i], x_right);
    gp << "set datafile separator whitespace\n"
       << "set output 'psd.png'\n"
       << "set title " << title << "\n"
       << (log_x ? "set logscale x\n" : "unset logscale x\n") << "set xrange [" << x_left << ":"
       << x_right << "]\n"
       << "set xlabel 'd / d_max'\n"
          "set ylabel 'cumulative volume fraction (steps: data, dashed: log-normal fit)'\n"
          "set yrange [0:1.05]\nset key below\n"
          "Phi(x, mu, sigma) = 0.5 * erfc(-(log(x) - mu) / (sigma * sqrt(2)))\n"
          "plot ";
    for (std::size_t i = 0; i < snapshots.size(); ++i) {
      gp << (i ? ", " : "") << "$cdf" << i << " using 1:2 with steps lw 2 lc " << i + 1 << " title "
         << quoted(snapshot_title(snapshots[i].at, target_label(snapshots[i])));
      if (measurements[i] && measurements[i]->log_normal) {
        const analysis::LogNormal& fit = measurements[i]->log_normal->parameters;
        gp << ", Phi(x, " << fit.mu << ", " << fit.sigma << ") with lines dt 2 lc " << i + 1
           << " title "
           << quoted(measurements[i]->log_normal_meaningful ? "fit" : "fit (too few fragments)");
      }
    }
    // The density's y range follows the data points, not the fitted PDF's tails.
    double y_low = 0.0, y_high = 0.0;
    for (const auto& m : measurements) {
      if (!m || !m->density)
        continue;
      for (double v : m->density->volume_density) {
        if (v > 0.0) {
          y_low = y_low > 0.0 ? std::min(y_low, v) : v;
          y_high = std::max(y_high, v);
        }
      }
    }
    if (y_high > 0.0) {
      gp << "\nset datafile separator ','\n"
         << "set output 'psd_density.png'\n"
         << "set title " << title
         << "\n"
         // Log bins: a log x over the bins, whatever the CDF's axis.
         << "set logscale xy\nset xrange [*:*]\nset yrange [" << y_low / 3.0 << ":" << y_high * 3.0
         << "]\n"
         << "set key top left\n"
            "set ylabel 'volume density of d / d_max (points: data, lines: log-normal fit)'\n"
            "plot ";
      for (std::size_t i = 0; i < snapshots.size(); ++i) {
        gp << (i ? ", " : "") << "'psd_density.csv' skip 1 index " << i
           << " using 2:($4>0?$4:1/0) with points pt 7 lc " << i + 1 << " title "
           << quoted(target_label(snapshots[i]));
        if (measurements[i] && measurements[i]->log_normal) {
          gp << ", '' skip 1 index " << i << " using 2:($5>0?$5:1/0) with lines lc " << i + 1
             << " notitle";
        }
      }
    }
    gp << "\nunset logscale\nset xrange [*:*]\nset datafile separator ','\n";
  }
  const auto& networks = sim.network_snapshots();
  if (!networks.empty()) {
    gp << "set output 'anisotropy.png'\n"
       << "set title " << title
       << "\nset xlabel 'zenith angle phi [deg]'\nset ylabel '<f_n>*(phi)'\nset yrange [0:*]\n"
          "set key below\nplot ";
    for (std::size_t i = 0; i < networks.size(); ++i) {
      const std::string load = "F " + number_text(networks[i].target_load) + " N";
      gp << (i ? ", " : "") << "'anisotropy.csv' skip 1 index " << i
         << " using 3:4 with linespoints lc " << i + 1 << " title " << quoted("all, " + load)
         << ", '' skip 1 index " << i << " using 3:5 with lines dt 2 lc " << i + 1 << " title "
         << quoted("generation < 4, " + load);
    }
    gp << "\nset output 'coordination.png'\n"
       << "set title " << title << "\n"
       << "set xlabel 'd / d_max'\nset ylabel 'mean coordination number z'\nset yrange [0:*]\n"
          "set key below\nplot ";
    for (std::size_t i = 0; i < networks.size(); ++i) {
      gp << (i ? ", " : "") << "'coordination.csv' skip 1 index " << i
         << " using 3:5 with linespoints lc " << i + 1 << " title "
         << quoted(
                snapshot_title(networks[i].at, "F " + number_text(networks[i].target_load) + " N"));
    }
    gp << "\n";
  }
  return gp.str();
}

// Runs gnuplot on dir/plots.gp with dir as its working directory and its output in
// dir/plots.log, without a shell (so no path is ever quoted for one). Returns why it failed:
// the exit status and the first lines of the log.
std::optional<std::string> run_gnuplot(const std::string& dir) {
  const std::string log_path = path_in(dir, "plots.log");
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addchdir_np(&actions, dir.c_str());
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log_path.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  char program[] = "gnuplot";
  char script[] = "plots.gp";
  char* argv[] = {program, script, nullptr};
  pid_t pid = 0;
  const int spawned = posix_spawnp(&pid, "gnuplot", &actions, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0)
    return std::string("cannot start gnuplot: ") + std::strerror(spawned);
  int status = 0;
  if (waitpid(pid, &status, 0) != pid)
    return std::string("lost gnuplot: ") + std::strerror(errno);
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0)
    return std::nullopt;
  std::ifstream log(log_path);
  std::string lines, line;
  for (int n = 0; n < 5 && std::getline(log, line); ++n)
    lines += "\n    " + line;
  return "gnuplot failed (" +
         (WIFEXITED(status) ? "exit status " + std::to_string(WEXITSTATUS(status))
                            : std::string("killed by a signal")) +
         "); the whole log is " + log_path + (lines.empty() ? "" : ":" + lines);
}

}  // namespace

Status write_run_outputs(const scene::Simulation& sim, const scene::SceneSpec& spec,
                         const std::string& dir, bool plots, std::ostream& log,
                         const std::string& stop_reason) {
  if (Status s = write_series(sim, path_in(dir, "series.csv")); !s)
    return s;
  if (Status s = write_psd(sim, path_in(dir, "psd.csv")); !s)
    return s;
  if (sim.stage_plan().fragment_table) {
    if (Status s = write_fragments(sim, path_in(dir, "fragments.csv")); !s)
      return s;
  }
  if (Status s = write_networks(sim, path_in(dir, "networks.csv")); !s)
    return s;
  std::vector<std::string> warnings = scene::run_warnings(spec, sim);
  const Measurements measurements = measure_snapshots(sim, warnings);
  if (Status s = write_psd_density(sim, measurements, path_in(dir, "psd_density.csv"),
                                   path_in(dir, "psd_fits.csv"));
      !s) {
    return s;
  }
  if (Status s = write_network_statistics(sim, path_in(dir, "anisotropy.csv"),
                                          path_in(dir, "coordination.csv"), warnings);
      !s) {
    return s;
  }
  if (plots) {
    if (!have_gnuplot()) {
      warnings.push_back(
          "plots: gnuplot is not installed (deploy/bootstrap.sh installs "
          "gnuplot-nox); the data files are written");
    } else {
      std::ofstream script(path_in(dir, "plots.gp"));
      script << plot_script(sim, spec, measurements);
      script.close();
      if (!script) {
        warnings.push_back("plots: cannot write " + path_in(dir, "plots.gp"));
      } else if (std::optional<std::string> failed = run_gnuplot(dir)) {
        warnings.push_back("plots: " + *failed);
      }
    }
  }
  if (Status s = write_summary(sim, spec, path_in(dir, "summary.json"), stop_reason, warnings); !s)
    return s;
  for (const std::string& warning : warnings)
    log << "warning: " << warning << '\n';
  return Status::Ok();
}

}  // namespace crush::server
