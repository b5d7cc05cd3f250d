#include "run_command.h"

#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <new>
#include <optional>
#include <ostream>
#include <unistd.h>

#include "crush/output/vtk_snapshot.h"
#include "crush/scene/run_report.h"
#include "crush/scene_io/scene_file.h"
#include "crush/scene/simulation.h"
#include "run_outputs.h"

namespace crush::server {
namespace {

// Set by SIGINT/SIGTERM during a run; the run loop stops between steps (or grains while
// building) and everything so far is written, marked interrupted. Lock-free, so a handler may
// store to it.
std::atomic<bool> interrupted{false};
static_assert(std::atomic<bool>::is_always_lock_free);

extern "C" void on_interrupt(int) {
  interrupted.store(true);
}

// Installs the handlers for the lifetime of a run and restores the previous ones after.
class InterruptScope {
 public:
  InterruptScope() {
    interrupted.store(false);
    previous_int_ = std::signal(SIGINT, on_interrupt);
    previous_term_ = std::signal(SIGTERM, on_interrupt);
  }
  ~InterruptScope() {
    std::signal(SIGINT, previous_int_);
    std::signal(SIGTERM, previous_term_);
  }
  InterruptScope(const InterruptScope&) = delete;
  InterruptScope& operator=(const InterruptScope&) = delete;

 private:
  void (*previous_int_)(int) = SIG_DFL;
  void (*previous_term_)(int) = SIG_DFL;
};

// outputs.snapshot_interval for a local run: <out>/snapshots/ gets each snapshot's two .vtp
// files as it is taken, and series.pvd is rewritten after each, so an interrupted run's series
// still opens. The first write error is kept and reported at the end.
class SnapshotFiles {
 public:
  SnapshotFiles(std::filesystem::path directory, std::optional<double> interval)
      : directory_(std::move(directory)), interval_(interval.value_or(0.0)) {}

  void on_sample(const scene::Simulation& simulation) {
    if (!error_.empty() || !output::snapshot_due(interval_, static_cast<int>(times_.size()),
                                                 simulation.current().time)) {
      return;
    }
    const int index = static_cast<int>(times_.size());
    const output::VtkSnapshot snapshot = output::vtk_snapshot(simulation);
    times_.push_back(snapshot.time);
    std::error_code ec;
    std::filesystem::create_directories(directory_, ec);
    if (write(output::grains_file_name(index), snapshot.grains_vtp) &&
        write(output::contacts_file_name(index), snapshot.contacts_vtp)) {
      write("series.pvd", output::pvd_series(times_));
    }
  }
  int taken() const { return static_cast<int>(times_.size()); }
  const std::string& error() const { return error_; }

 private:
  bool write(const std::string& name, const std::string& text) {
    std::ofstream file(directory_ / name);
    file << text;
    if (!file.flush()) {
      error_ = "snapshots: cannot write " + (directory_ / name).string();
      return false;
    }
    return true;
  }
  std::filesystem::path directory_;
  double interval_;
  std::vector<double> times_;
  std::string error_;
};

}  // namespace

int run_scene(const RunOptions& options, std::ostream& out, std::ostream& err) {
  Result<scene::SceneSpec> spec = scene::load_scene_file(options.scene_path);
  if (!spec) {
    err << "crushd run: " << spec.error().message << '\n';
    return 2;
  }
  if (options.seed)
    spec->seed = *options.seed;
  InterruptScope interrupt_scope;
  Result<std::unique_ptr<scene::Simulation>> simulation =
      scene::Simulation::create(*spec, [] { return interrupted.load(); });
  if (!simulation) {
    err << "crushd run: "
        << (interrupted ? "interrupted while building the scene" : simulation.error().message)
        << '\n';
    return interrupted ? 130 : 2;
  }
  std::error_code ec;
  std::filesystem::create_directories(options.out_dir, ec);
  if (ec) {
    err << "crushd run: --out: cannot create " << options.out_dir << ": " << ec.message() << '\n';
    return 2;
  }
  out << "crushd run: " << (spec->name.empty() ? options.scene_path : spec->name) << '\n';
  auto& sim = **simulation;
  out << "stages: " << scene::describe_line(sim.stage_plan()) << '\n';
  const bool draw_bar = options.progress_bar && isatty(STDERR_FILENO) != 0;
  SnapshotFiles snapshots(std::filesystem::path(options.out_dir) / "snapshots",
                          spec->outputs.snapshot_interval);
  const auto progress = [&](const scene::Progress& p) {
    snapshots.on_sample(sim);
    if (!draw_bar)
      return;
    err << '\r' << std::setw(11) << scene::to_string(p.phase) << std::fixed << std::setw(6)
        << std::setprecision(1) << 100.0 * scene::stop_progress(*spec, p) << "%  t "
        << std::setprecision(3) << p.time << " s  u_z " << std::setprecision(2)
        << 100.0 * p.plate_displacement << " cm  F " << std::setprecision(2)
        << p.plate_force / 1000.0 << " kN  A " << std::setprecision(1) << 1e4 * p.fracture_area
        << " cm2  fragments " << p.fragments << "  " << std::setprecision(0) << p.steps_per_second
        << " steps/s   " << std::flush;
  };
  Result<scene::RunSummary> summary = Error::internal("");
  try {
    summary = sim.run(progress, &interrupted);
  } catch (const std::bad_alloc&) {
    summary = Error{ErrorCode::kResourceExhausted, "out of memory while stepping"};
  }
  if (draw_bar)
    err << '\n';
  if (!summary) {
    err << "crushd run: " << summary.error().message << '\n';
    return 1;
  }
  if (summary->cancelled)
    summary->stop_reason = "interrupted";
  Status written =
      write_run_outputs(sim, *spec, options.out_dir, options.plots, out, summary->stop_reason);
  if (!written) {
    err << "crushd run: " << written.error().message << '\n';
    return 1;
  }
  if (!snapshots.error().empty()) {
    err << "crushd run: " << snapshots.error() << '\n';
    return 1;
  }
  if (snapshots.taken() > 0) {
    out << snapshots.taken() << " ParaView snapshots in " << options.out_dir
        << "/snapshots (open series.pvd)\n";
  }
  const scene::Progress& last = summary->final_state;
  out << "stopped by " << summary->stop_reason << " after " << last.step << " steps: u_z "
      << 100.0 * last.plate_displacement << " cm, F " << last.plate_force / 1000.0 + 0.0 << " kN, "
      << last.fragments << " fragments (" << last.fragments_ever << " ever), A "
      << 1e4 * last.fracture_area << " cm2\noutputs in " << options.out_dir << '\n';
  return summary->cancelled ? 130 : 0;
}

}  // namespace crush::server
