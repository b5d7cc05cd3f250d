#include "jobs/job_messages.h"

#include <cmath>
#include <limits>

namespace crush::jobs {

std::string state_name(storage::JobState state) {
  return crush::v1::JobState_Name(static_cast<crush::v1::JobState>(state));  // same numbers
}

crush::v1::SeriesSample sample_message(const storage::SeriesRow& r) {
  crush::v1::SeriesSample s;
  s.set_step(r.step);
  s.set_time(r.time);
  if (!std::isnan(r.plate_displacement))
    s.set_plate_displacement(r.plate_displacement);
  if (!std::isnan(r.plate_height))
    s.set_plate_height(r.plate_height);
  if (!std::isnan(r.plate_force))
    s.set_plate_force(r.plate_force);
  s.set_plate_force_peak(r.plate_force_peak);
  s.set_fracture_area(r.fracture_area);
  s.set_fragments(static_cast<int>(r.fragments));
  s.set_kinetic_energy(r.kinetic_energy);
  s.set_sweeps(static_cast<int>(r.sweeps));
  s.set_residual(r.residual);
  s.set_steps_per_second(r.steps_per_second);
  s.set_phase(crush::v1::Phase_IsValid(r.phase) ? static_cast<crush::v1::Phase>(r.phase)
                                                : crush::v1::PHASE_UNSPECIFIED);
  if (!std::isnan(r.progress))
    s.set_progress(r.progress);
  if (!std::isnan(r.inertial_number))
    s.set_inertial_number(r.inertial_number);
  s.set_stop_reason(r.stop_reason);
  if (!std::isnan(r.applied_load))
    s.set_applied_load(r.applied_load);
  return s;
}

storage::SeriesRow series_row_of(const crush::v1::SeriesSample& s) {
  const double none = std::numeric_limits<double>::quiet_NaN();
  storage::SeriesRow r;
  r.step = s.step();
  r.time = s.time();
  r.plate_displacement = s.has_plate_displacement() ? s.plate_displacement() : none;
  r.plate_height = s.has_plate_height() ? s.plate_height() : none;
  r.plate_force = s.has_plate_force() ? s.plate_force() : none;
  r.plate_force_peak = s.plate_force_peak();
  r.fracture_area = s.fracture_area();
  r.fragments = s.fragments();
  r.kinetic_energy = s.kinetic_energy();
  r.sweeps = s.sweeps();
  r.residual = s.residual();
  r.steps_per_second = s.steps_per_second();
  r.phase = s.phase();
  r.progress = s.has_progress() ? s.progress() : none;
  r.inertial_number = s.has_inertial_number() ? s.inertial_number() : none;
  r.stop_reason = s.stop_reason();
  r.applied_load = s.has_applied_load() ? s.applied_load() : none;
  return r;
}

JobOutputs outputs_of(const crush::v1::ReportProgressRequest& report) {
  JobOutputs out;
  for (const crush::v1::ReportedSample& s : report.samples()) {
    out.samples.push_back(series_row_of(s.sample()));
    out.fracture_counts.push_back(s.fracture_count());
  }
  for (const crush::v1::ReportedPsd& p : report.psds()) {
    storage::PsdRow row;
    row.index = p.index();
    row.trigger = p.trigger();
    row.target = p.target();
    row.plate_height = p.plate_height();
    row.plate_force = p.plate_force();
    row.diameters.assign(p.diameters().begin(), p.diameters().end());
    row.volumes.assign(p.volumes().begin(), p.volumes().end());
    row.step = p.step();
    out.psds.push_back(std::move(row));
  }
  for (const crush::v1::ReportedNetwork& n : report.networks()) {
    storage::NetworkRow row;
    row.index = n.index();
    row.target_load = n.target_load();
    row.plate_height = n.plate_height();
    row.plate_force = n.plate_force();
    row.step = n.step();
    row.pairs.assign(n.pairs().begin(), n.pairs().end());
    row.diameters.assign(n.diameters().begin(), n.diameters().end());
    row.generations.assign(n.generations().begin(), n.generations().end());
    out.networks.push_back(std::move(row));
  }
  if (report.has_vtk_snapshot()) {
    const crush::v1::ReportedVtkSnapshot& v = report.vtk_snapshot();
    out.vtk_snapshot = storage::VtkSnapshotRow{
        "", "", v.index(), v.step(), v.time(), v.grains_vtp(), v.contacts_vtp()};
  }
  out.step = report.step();
  out.sweep_cap_steps = report.sweep_cap_steps();
  out.progress = report.progress();
  return out;
}

crush::v1::PsdSnapshot psd_message(const storage::PsdRow& row) {
  crush::v1::PsdSnapshot snapshot;
  snapshot.set_trigger(row.trigger);
  snapshot.set_target(row.target);
  snapshot.set_plate_height(row.plate_height);
  snapshot.set_plate_force(row.plate_force);
  snapshot.set_fragments(static_cast<int>(row.diameters.size()));
  snapshot.set_step(row.step);
  return snapshot;
}

crush::v1::Fragment fragment_message(const storage::FragmentRow& r) {
  crush::v1::Fragment f;
  f.set_id(r.id);
  f.set_parent(r.parent);
  f.set_generation(r.generation);
  f.set_birth_step(r.birth_step);
  f.set_birth_plate_displacement(r.birth_u_z);
  f.set_birth_plate_load(r.birth_load);
  f.set_volume(r.volume);
  f.set_diameter(r.diameter);
  f.set_death_step(r.death_step);
  f.set_death(r.death);
  return f;
}

storage::FragmentRow fragment_row_of(const crush::v1::Fragment& f) {
  return {f.id(),
          f.parent(),
          f.generation(),
          f.birth_step(),
          f.birth_plate_displacement(),
          f.birth_plate_load(),
          f.volume(),
          f.diameter(),
          f.death_step(),
          f.death()};
}

crush::v1::ReportProgressRequest progress_report(const JobOutputs& outputs) {
  crush::v1::ReportProgressRequest report;
  for (std::size_t i = 0; i < outputs.samples.size(); ++i) {
    crush::v1::ReportedSample* sample = report.add_samples();
    *sample->mutable_sample() = sample_message(outputs.samples[i]);
    sample->set_fracture_count(outputs.fracture_counts[i]);
  }
  for (const storage::PsdRow& row : outputs.psds) {
    crush::v1::ReportedPsd* p = report.add_psds();
    p->set_index(row.index);
    p->set_trigger(row.trigger);
    p->set_target(row.target);
    p->set_plate_height(row.plate_height);
    p->set_plate_force(row.plate_force);
    p->mutable_diameters()->Add(row.diameters.begin(), row.diameters.end());
    p->mutable_volumes()->Add(row.volumes.begin(), row.volumes.end());
    p->set_step(row.step);
  }
  for (const storage::NetworkRow& row : outputs.networks) {
    crush::v1::ReportedNetwork* n = report.add_networks();
    n->set_index(row.index);
    n->set_target_load(row.target_load);
    n->set_plate_height(row.plate_height);
    n->set_plate_force(row.plate_force);
    n->set_step(row.step);
    n->mutable_pairs()->Add(row.pairs.begin(), row.pairs.end());
    n->mutable_diameters()->Add(row.diameters.begin(), row.diameters.end());
    n->mutable_generations()->Add(row.generations.begin(), row.generations.end());
  }
  if (outputs.vtk_snapshot) {
    crush::v1::ReportedVtkSnapshot* v = report.mutable_vtk_snapshot();
    v->set_index(outputs.vtk_snapshot->index);
    v->set_step(outputs.vtk_snapshot->step);
    v->set_time(outputs.vtk_snapshot->time);
    v->set_grains_vtp(outputs.vtk_snapshot->grains_vtp);
    v->set_contacts_vtp(outputs.vtk_snapshot->contacts_vtp);
  }
  report.set_step(outputs.step);
  report.set_sweep_cap_steps(outputs.sweep_cap_steps);
  report.set_progress(outputs.progress);
  return report;
}

}  // namespace crush::jobs
