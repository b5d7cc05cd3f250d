#include "jobs/job_outputs.h"

#include <limits>

#include "crush/output/vtk_snapshot.h"
#include "crush/scene/run_report.h"
#include "crush/v1/crush_service.pb.h"

namespace crush::jobs {
namespace {

crush::v1::Phase phase_message(scene::Phase phase) {
  switch (phase) {
    case scene::Phase::kPreparation:
      return crush::v1::PREPARATION;
    case scene::Phase::kLoading:
      return crush::v1::LOADING;
    case scene::Phase::kDone:
      return crush::v1::DONE;
  }
  return crush::v1::PHASE_UNSPECIFIED;
}

// The stored form of a network snapshot: its contact points flat, (a, b, n, f_n) each.
storage::NetworkRow network_row(const scene::NetworkSnapshot& n, int index) {
  storage::NetworkRow row;
  row.index = index;
  row.target_load = n.target_load;
  row.plate_height = n.at.plate_height;
  row.plate_force = n.at.plate_force;
  row.step = n.at.step;
  for (const scene::NetworkSnapshot::Contact& c : n.contacts) {
    row.pairs.insert(row.pairs.end(),
                     {static_cast<double>(c.grain_a), static_cast<double>(c.grain_b), c.normal[0],
                      c.normal[1], c.normal[2], c.normal_force});
  }
  row.diameters = n.diameters;
  row.generations.assign(n.generations.begin(), n.generations.end());
  return row;
}

storage::PsdRow psd_row(const scene::PsdSnapshot& psd, int index) {
  storage::PsdRow row;
  row.index = index;
  row.trigger = psd.trigger;
  row.target = psd.target;
  row.plate_height = psd.at.plate_height;
  row.plate_force = psd.at.plate_force;
  row.diameters = psd.diameters;
  row.volumes = psd.volumes;
  row.step = psd.at.step;
  return row;
}

}  // namespace

storage::SeriesRow series_row(const scene::SceneSpec& spec, const scene::Progress& p) {
  const bool plate = p.phase != scene::Phase::kPreparation;
  const double none = std::numeric_limits<double>::quiet_NaN();
  storage::SeriesRow r;
  r.step = p.step;
  r.time = p.time;
  r.plate_displacement = plate ? p.plate_displacement : none;
  r.plate_height = plate ? p.plate_height : none;
  r.plate_force = plate ? p.plate_force : none;
  r.plate_force_peak = p.plate_force_peak;
  r.fracture_area = p.fracture_area;
  r.fragments = p.fragments;
  r.kinetic_energy = p.kinetic_energy;
  r.sweeps = p.sweeps;
  r.residual = p.residual;
  r.steps_per_second = p.steps_per_second;
  r.phase = phase_message(p.phase);
  r.progress = scene::stop_progress(spec, p);
  r.inertial_number = p.inertial_number;
  r.stop_reason = p.stop_reason;
  r.applied_load = p.applied_load;
  return r;
}

std::string wall_limit_error(double job_wall_limit) {
  return "wall-clock limit: the job ran longer than the server's --job-wall-limit of " +
         std::to_string(job_wall_limit) + " s";
}

std::vector<storage::FragmentRow> fragment_rows(const scene::Simulation& sim) {
  std::vector<storage::FragmentRow> rows;
  if (!sim.stage_plan().fragment_table)
    return rows;  // outputs.fragment_table false, or no fracture stage
  for (const fracture::FragmentRecord& r : sim.fragment_table()) {
    rows.push_back({r.id, r.parent, r.generation, r.birth.step, r.birth.plate_displacement,
                    r.birth.plate_load, r.volume, r.diameter, r.death_step,
                    fracture::to_string(r.death)});
  }
  return rows;
}

OutputCollector::OutputCollector(const scene::SceneSpec& spec, const ResumePoint& resume)
    : spec_(spec),
      resume_(resume),
      initial_grains_(spec.grains.explicit_grains.empty()
                          ? spec.grains.count
                          : static_cast<int>(spec.grains.explicit_grains.size())),
      psds_seen_(static_cast<std::size_t>(resume.psds)),
      vtk_snapshots_(resume.vtk_snapshots) {}

JobOutputs OutputCollector::collect(const scene::Simulation& sim) {
  JobOutputs out;
  for (; series_seen_ < sim.series().size(); ++series_seen_) {
    const scene::Progress& p = sim.series()[series_seen_];
    if (p.step <= resume_.last_sample_step)
      continue;  // recorded before the interruption
    out.samples.push_back(series_row(spec_, p));
    // Each split turns one record into three (the parent and two children).
    out.fracture_counts.push_back((p.fragments_ever - initial_grains_) / 2);
    last_sample_step_ = p.step;
  }
  const double snapshot_interval = spec_.outputs.snapshot_interval.value_or(0.0);
  if (!out.samples.empty() && snapshot_interval > 0.0 &&
      output::snapshot_due(snapshot_interval, vtk_snapshots_, sim.current().time)) {
    const output::VtkSnapshot snapshot = output::vtk_snapshot(sim);
    out.vtk_snapshot = storage::VtkSnapshotRow{
        "", "", vtk_snapshots_, snapshot.step, snapshot.time, snapshot.grains_vtp,
        snapshot.contacts_vtp};
    ++vtk_snapshots_;
  }
  for (; psds_seen_ < sim.psd_snapshots().size(); ++psds_seen_) {
    out.psds.push_back(
        psd_row(sim.psd_snapshots()[psds_seen_], static_cast<int>(psds_seen_)));
  }
  // Network snapshots have no event; saving one again after a resume replaces it.
  for (; networks_seen_ < sim.network_snapshots().size(); ++networks_seen_) {
    out.networks.push_back(network_row(sim.network_snapshots()[networks_seen_],
                                       static_cast<int>(networks_seen_)));
  }
  out.step = sim.current().step;
  out.sweep_cap_steps = sim.sweep_cap_steps();
  out.progress = scene::stop_progress(spec_, sim.current());
  return out;
}

JobOutputs OutputCollector::last_sample(const scene::Simulation& sim,
                                        const std::string& stop_reason) {
  JobOutputs out = collect(sim);
  scene::Progress p = sim.current();
  if (!out.samples.empty() && out.samples.back().step == p.step) {
    out.samples.back().stop_reason = stop_reason;  // this step's sample is the last one
    return out;
  }
  if (p.step <= std::max(last_sample_step_, resume_.last_sample_step))
    return out;
  p.stop_reason = stop_reason;
  out.samples.push_back(series_row(spec_, p));
  out.fracture_counts.push_back((p.fragments_ever - initial_grains_) / 2);
  last_sample_step_ = p.step;
  return out;
}

}  // namespace crush::jobs
