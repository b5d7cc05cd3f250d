// What a running job hands to the store, read off its simulation. A job's run produces, step by
// step, series samples, PSD and contact-network snapshots and ParaView snapshots, and at its
// end the fragment table. An OutputCollector turns what the simulation accumulated since its
// last call into a JobOutputs batch of store rows; JobService records a batch (persisted, then
// announced). The in-process workers and `crushd work` collect the same way, so a job's stored
// results do not depend on where it ran.
//
// A resumed run (restored from a checkpoint) passes again over the steps between its checkpoint
// and the interruption. ResumePoint says what the job's events already hold, and the collector
// leaves that out, so nothing is recorded twice.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "crush/scene/scene_spec.h"
#include "crush/scene/simulation.h"
#include "storage/store.h"

namespace crush::jobs {

// What a job had recorded when it was interrupted (from its stored events and snapshots).
struct ResumePoint {
  std::int64_t last_sample_step = -1;  // the step of its last series sample; -1: none
  int psds = 0;                        // PSD snapshots recorded (they have events)
  int fracture_count = -1;             // its last fracture_count event; -1: none
  int vtk_snapshots = 0;               // ParaView snapshots stored
};

// One batch. Rows carry no study or job id (the recorder fills them in).
struct JobOutputs {
  std::vector<storage::SeriesRow> samples;
  std::vector<int> fracture_counts;       // per sample: fractures so far (each split is one)
  std::vector<storage::PsdRow> psds;      // index: the position in the run's PSD snapshots
  std::vector<storage::NetworkRow> networks;
  std::optional<storage::VtkSnapshotRow> vtk_snapshot;
  std::int64_t step = 0;  // the run's state after the batch: step, steps at the sweep cap and
  std::int64_t sweep_cap_steps = 0;  // progress in [0, 1] (scene::stop_progress)
  double progress = 0.0;
};

class OutputCollector {
 public:
  OutputCollector(const scene::SceneSpec& spec, const ResumePoint& resume);
  // What the simulation added since the last call (after its resume point).
  JobOutputs collect(const scene::Simulation& sim);
  // collect(), then a last sample of the run's current state with `stop_reason`, for a run the
  // service ends from outside (cancelled, or past --job-wall-limit): the series then ends
  // where the run did. If this step has a sample of its own, that one carries the reason; none
  // is added if the last sample, already recorded, is of this step.
  JobOutputs last_sample(const scene::Simulation& sim, const std::string& stop_reason);

 private:
  const scene::SceneSpec& spec_;
  ResumePoint resume_;
  int initial_grains_;
  std::size_t series_seen_ = 0;
  std::size_t psds_seen_ = 0;
  std::size_t networks_seen_ = 0;
  int vtk_snapshots_ = 0;
  std::int64_t last_sample_step_ = -1;
};

// The stop reason of the last sample of a cancelled run.
inline constexpr const char* kCancelledStopReason = "cancelled";

// A job that ran past the server's --job-wall-limit (s) on one worker, in-process or remote:
// FAILED with this stop reason and error.
inline constexpr const char* kWallTimeLimitStopReason = "wall_time_limit";
std::string wall_limit_error(double job_wall_limit);

// The stored form of a sample: the plate's u_z, h and F are NaN (NULL) while preparing, when
// there is no plate.
storage::SeriesRow series_row(const scene::SceneSpec& spec, const scene::Progress& progress);
// The fragment table at the end of a run; empty if the stage plan keeps none.
std::vector<storage::FragmentRow> fragment_rows(const scene::Simulation& sim);

}  // namespace crush::jobs
