#include "run_outputs.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <ostream>
#include <vector>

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
                     const std::string& path) {
  std::ofstream f(path);
  if (!f)
    return Error::invalid_argument("cannot write " + path);
  const scene::Progress p = sim.current();
  f.precision(10);
  f << "{\n  \"scene\": \"" << spec.name << "\",\n  \"seed\": " << spec.seed
    << ",\n  \"stop_reason\": \"" << sim.stop_reason() << "\",\n  \"steps\": " << p.step
    << ",\n  \"time_s\": " << p.time << ",\n  \"u_z_m\": " << p.plate_displacement
    << ",\n  \"force_N\": " << p.plate_force << ",\n  \"fracture_area_m2\": " << p.fracture_area
    << ",\n  \"fragments\": " << p.fragments << ",\n  \"fragments_ever\": " << p.fragments_ever
    << ",\n  \"psd_snapshots\": " << sim.psd_snapshots().size()
    << ",\n  \"network_snapshots\": " << sim.network_snapshots().size() << ",\n  \"state_hash\": \""
    << std::hex << sim.state_hash() << std::dec << "\"\n}\n";
  return Status::Ok();
}

bool have_gnuplot() {
  return std::system("command -v gnuplot >/dev/null 2>&1") == 0;
}

void plot(const std::string& dir, std::ostream& log) {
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
        "with steps title sprintf('snapshot %d', i)\n";
  gp.close();
  const std::string command = "gnuplot '" + script + "' 2>" + path_in(dir, "plots.log");
  if (std::system(command.c_str()) != 0) {
    log << "plots: gnuplot failed, see " << path_in(dir, "plots.log") << '\n';
  }
}

}  // namespace

Status write_run_outputs(const scene::Simulation& sim, const scene::SceneSpec& spec,
                         const std::string& dir, bool plots, std::ostream& log) {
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
  if (Status s = write_summary(sim, spec, path_in(dir, "summary.json")); !s)
    return s;
  if (plots) {
    if (have_gnuplot()) {
      plot(dir, log);
    } else {
      log << "plots: gnuplot not installed (deploy/bootstrap.sh installs gnuplot-nox)\n";
    }
  }
  return Status::Ok();
}

}  // namespace crush::server
