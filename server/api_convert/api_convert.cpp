#include "api_convert/api_convert.h"

#include "jobs/job_messages.h"

namespace crush::api_convert {
namespace {

crush::v1::JobState state_message(storage::JobState state) {
  return static_cast<crush::v1::JobState>(state);  // the same numbers (store.h)
}

template <typename Query, typename Request>
Query row_query(const Request& request) {
  Query query;
  query.job = request.job();
  query.page_size = request.page_size();
  query.page_token = request.page_token();
  return query;
}

template <typename Message>
void describe(const jobs::SnapshotAnswer& answer, Message& message) {
  message.set_name(answer.name);
  message.set_sweep_field(answer.sweep_field);
  message.set_sweep_value(answer.sweep_value);
  for (const std::string& warning : answer.warnings)
    message.add_warnings(warning);
}

crush::v1::SnapshotUsed psd_used_message(const jobs::SnapshotUsed& used) {
  crush::v1::SnapshotUsed message;
  message.set_job(used.job);
  message.set_trigger(used.trigger);
  message.set_target(used.target);
  message.set_plate_height(used.plate_height);
  message.set_plate_force(used.plate_force);
  message.set_step(used.step);
  message.set_fragments(used.fragments);
  message.mutable_same_step_targets()->Add(used.same_step_targets.begin(),
                                           used.same_step_targets.end());
  return message;
}

// The fields Anisotropy and Coordination share.
template <typename Message>
void describe_network(const jobs::NetworkAnswer& answer, Message& message) {
  describe(answer, message);
  message.set_realizations(static_cast<int>(answer.snapshots.size()));
  for (const jobs::SnapshotUsed& used : answer.snapshots) {
    crush::v1::NetworkSnapshotUsed* m = message.add_snapshots();
    m->set_job(used.job);
    m->set_target(used.target);
    m->set_plate_height(used.plate_height);
    m->set_plate_force(used.plate_force);
    m->set_step(used.step);
    m->set_contacts(used.contacts);
    m->set_grains(used.grains);
    m->mutable_same_step_targets()->Add(used.same_step_targets.begin(),
                                        used.same_step_targets.end());
  }
}

}  // namespace

jobs::StudyRequest study_request(const crush::v1::CreateStudyRequest& request) {
  jobs::StudyRequest study;
  study.scene = request.scene();
  study.realizations = request.realizations();
  study.seeds.assign(request.seeds().begin(), request.seeds().end());
  study.sweep_field = request.sweep().field();
  study.sweep_values.assign(request.sweep().values().begin(), request.sweep().values().end());
  study.request_id = request.request_id();
  return study;
}

jobs::StudyListQuery study_list_query(const crush::v1::ListStudiesRequest& request) {
  jobs::StudyListQuery query;
  query.page_size = request.page_size();
  query.page_token = request.page_token();
  if (request.state_filter() != crush::v1::JOB_STATE_UNSPECIFIED)
    query.state_filter = static_cast<storage::JobState>(request.state_filter());
  query.encoded_bytes = [](const jobs::StudyInfo& study) {
    return study_message(study).ByteSizeLong();
  };
  return query;
}

jobs::JobListQuery job_list_query(const crush::v1::ListJobsRequest& request) {
  return {request.parent(), request.page_size(), request.page_token()};
}

jobs::SeriesQuery series_query(const crush::v1::GetSeriesRequest& request) {
  jobs::SeriesQuery query = row_query<jobs::SeriesQuery>(request);
  query.encoded_bytes = [](const storage::SeriesRow& row) {
    return jobs::sample_message(row).ByteSizeLong();
  };
  return query;
}

jobs::FragmentQuery fragment_query(const crush::v1::GetFragmentsRequest& request) {
  jobs::FragmentQuery query = row_query<jobs::FragmentQuery>(request);
  query.encoded_bytes = [](const storage::FragmentRow& row) {
    return jobs::fragment_message(row).ByteSizeLong();
  };
  return query;
}

jobs::DistributionQuery distribution_query(const crush::v1::GetDistributionRequest& request) {
  jobs::DistributionQuery query;
  query.name = request.name();
  if (request.at_case() == crush::v1::GetDistributionRequest::kPlateHeight)
    query.plate_height = request.plate_height();
  if (request.at_case() == crush::v1::GetDistributionRequest::kPlateLoad)
    query.plate_load = request.plate_load();
  query.bins = request.bins();
  if (request.has_sweep_value())
    query.sweep_value = request.sweep_value();
  return query;
}

jobs::CollapseQuery collapse_query(const crush::v1::GetCollapseRequest& request) {
  jobs::CollapseQuery query;
  query.name = request.name();
  query.plate_heights.assign(request.plate_heights().begin(), request.plate_heights().end());
  if (request.has_sweep_value())
    query.sweep_value = request.sweep_value();
  return query;
}

jobs::NetworkQuery network_query(const crush::v1::GetNetworkRequest& request) {
  jobs::NetworkQuery query;
  query.name = request.name();
  query.plate_load = request.plate_load();
  query.bins = request.bins();
  if (request.has_sweep_value())
    query.sweep_value = request.sweep_value();
  return query;
}

jobs::LeaseRequest lease_request(const crush::v1::LeaseJobRequest& request) {
  return {request.request_id(), request.worker(), request.study(), request.slurm_job()};
}

crush::v1::Study study_message(const jobs::StudyInfo& study) {
  crush::v1::Study message;
  message.set_name("studies/" + study.row.id);
  *message.mutable_scene() = study.scene->scene;
  message.mutable_seeds()->Add(study.seeds.begin(), study.seeds.end());
  message.mutable_sweep()->set_field(study.row.sweep_field);
  message.mutable_sweep()->mutable_values()->Add(study.row.sweep_values.begin(),
                                                 study.row.sweep_values.end());
  message.set_state(state_message(study.state));
  message.set_job_count(study.job_count);
  message.set_jobs_succeeded(study.jobs_succeeded);
  message.set_jobs_failed(study.jobs_failed);
  message.set_jobs_cancelled(study.jobs_cancelled);
  message.set_create_time_unix_ms(study.row.create_time_ms);
  message.set_update_time_unix_ms(study.update_time_ms);
  for (const std::string& line : study.scene->stages)
    message.add_stages(line);
  for (const std::string& line : study.scene->stages_by_sweep)
    message.add_stages_by_sweep(line);
  return message;
}

crush::v1::ListStudiesResponse study_page_message(const jobs::StudyPage& page) {
  crush::v1::ListStudiesResponse message;
  for (const jobs::StudyInfo& study : page.studies)
    *message.add_studies() = study_message(study);
  message.set_next_page_token(page.next_page_token);
  return message;
}

crush::v1::Job job_message(const jobs::JobInfo& job) {
  const storage::JobRow& row = job.row;
  crush::v1::Job message;
  message.set_name("studies/" + row.study_id + "/jobs/" + row.id);
  message.set_seed(row.seed);
  message.set_sweep_value(row.sweep_value);
  message.set_state(state_message(row.state));
  message.set_error(row.error);
  message.set_progress(row.progress);
  message.set_step(row.step);
  message.set_sweep_cap_steps(row.sweep_cap_steps);
  message.set_stop_reason(row.stop_reason);
  message.set_create_time_unix_ms(row.create_time_ms);
  message.set_update_time_unix_ms(row.update_time_ms);
  for (const std::string& warning : row.warnings)
    message.add_warnings(warning);
  message.set_slurm_job(job.slurm_job);
  return message;
}

crush::v1::ListJobsResponse job_list_message(const jobs::JobList& list) {
  crush::v1::ListJobsResponse message;
  for (const jobs::JobInfo& job : list.jobs)
    *message.add_jobs() = job_message(job);
  message.set_next_page_token(list.next_page_token);
  return message;
}

crush::v1::GetSeriesResponse series_page_message(const jobs::SeriesPage& page) {
  crush::v1::GetSeriesResponse message;
  for (const storage::SeriesRow& row : page.rows)
    *message.add_samples() = jobs::sample_message(row);
  message.set_next_page_token(page.next_page_token);
  return message;
}

crush::v1::GetFragmentsResponse fragment_page_message(const jobs::FragmentPage& page) {
  crush::v1::GetFragmentsResponse message;
  for (const storage::FragmentRow& row : page.rows)
    *message.add_fragments() = jobs::fragment_message(row);
  message.set_next_page_token(page.next_page_token);
  return message;
}

crush::v1::Distribution distribution_message(const jobs::DistributionAnswer& answer) {
  crush::v1::Distribution message;
  describe(answer, message);
  for (const jobs::SnapshotUsed& used : answer.snapshots)
    *message.add_snapshots() = psd_used_message(used);
  const analysis::PsdMeasurement& m = answer.measurement;
  message.set_realizations(m.realizations);
  message.set_fragments(m.fragments);
  message.mutable_x()->Add(m.x.begin(), m.x.end());
  message.mutable_cumulative_volume_fraction()->Add(m.cvf_mean.begin(), m.cvf_mean.end());
  message.mutable_cumulative_volume_fraction_sd()->Add(m.cvf_sd.begin(), m.cvf_sd.end());
  if (m.density) {
    const analysis::BinnedDensity& d = *m.density;
    message.mutable_bin_centres()->Add(d.centres.begin(), d.centres.end());
    message.mutable_number_density()->Add(d.number_density.begin(), d.number_density.end());
    message.mutable_volume_density()->Add(d.volume_density.begin(), d.volume_density.end());
  }
  if (m.log_normal) {
    message.set_log_normal_mu(m.log_normal->parameters.mu);
    message.set_log_normal_sigma(m.log_normal->parameters.sigma);
  }
  message.set_log_normal_fragments(m.log_normal_fragments);
  message.set_log_normal_meaningful(m.log_normal_meaningful);
  if (m.power_law) {
    message.set_power_law_alpha(m.power_law->alpha);
    message.set_power_law_alpha_error(m.power_law->standard_error);
    message.set_power_law_x_min(m.power_law->x_min);
  }
  message.set_power_law_fragments(m.power_law_fragments);
  message.set_power_law_meaningful(m.power_law_meaningful);
  return message;
}

crush::v1::Collapse collapse_message(const jobs::CollapseAnswer& answer) {
  crush::v1::Collapse message;
  describe(answer, message);
  for (const jobs::SnapshotUsed& used : answer.snapshots)
    *message.add_snapshots() = psd_used_message(used);
  const analysis::CollapseMeasurement& m = answer.measurement;
  message.set_realizations(m.realizations);
  message.set_gamma(m.pooled.gamma);
  message.set_spread(m.pooled.spread);
  message.set_gamma_mean(m.gamma_mean);
  message.set_gamma_sd(m.gamma_sd);
  message.set_realizations_fitted(m.realizations_fitted);
  message.mutable_targets()->Add(answer.targets.begin(), answer.targets.end());
  message.mutable_mean_plate_heights()->Add(m.mean_plate_heights.begin(),
                                            m.mean_plate_heights.end());
  for (std::size_t r = 0; r < answer.jobs.size(); ++r) {
    crush::v1::RealizationCollapse* own = message.add_per_realization();
    own->set_job(answer.jobs[r]);
    own->set_heights(answer.heights[r]);
    if (m.gammas[r])
      own->set_gamma(*m.gammas[r]);
  }
  return message;
}

crush::v1::Anisotropy anisotropy_message(const jobs::NetworkAnswer& answer) {
  crush::v1::Anisotropy message;
  describe_network(answer, message);
  const analysis::NetworkMeasurement& m = answer.measurement;
  message.mutable_phi_centre()->Add(m.phi_centre.begin(), m.phi_centre.end());
  message.mutable_fn_star_all()->Add(m.fn_star_all.begin(), m.fn_star_all.end());
  message.mutable_fn_star_all_sd()->Add(m.fn_star_all_sd.begin(), m.fn_star_all_sd.end());
  message.mutable_fn_star_young()->Add(m.fn_star_young.begin(), m.fn_star_young.end());
  message.mutable_fn_star_young_sd()->Add(m.fn_star_young_sd.begin(), m.fn_star_young_sd.end());
  message.set_contacts(m.contacts);
  message.set_young_contacts(m.young_contacts);
  return message;
}

crush::v1::Coordination coordination_message(const jobs::NetworkAnswer& answer) {
  crush::v1::Coordination message;
  describe_network(answer, message);
  const analysis::NetworkMeasurement& m = answer.measurement;
  for (const analysis::SizeBin& bin : m.coordination) {
    message.add_x_centre(bin.x_centre);
    message.add_grains(bin.count);
    message.add_mean_coordination(bin.mean);
    message.add_mean_coordination_sd(bin.standard_deviation);
  }
  if (m.coordination_fit) {
    message.set_fit_amplitude(m.coordination_fit->amplitude);
    message.set_fit_rate(m.coordination_fit->rate);
    message.set_fit_rate_error(m.coordination_fit->rate_standard_error);
    message.set_fit_bins(m.coordination_fit->count);
  }
  return message;
}

crush::v1::LeaseJobResponse lease_message(const std::optional<jobs::LeaseGrant>& grant) {
  crush::v1::LeaseJobResponse message;
  if (!grant)
    return message;
  message.set_lease_id(grant->lease_id);
  message.set_job(grant->job);
  *message.mutable_scene() = grant->scene;
  message.set_checkpoint(std::string(grant->checkpoint.begin(), grant->checkpoint.end()));
  message.set_lease_seconds(grant->lease_seconds);
  message.set_checkpoint_interval(grant->checkpoint_interval);
  message.set_job_wall_limit(grant->job_wall_limit);
  message.set_last_sample_step(grant->last_sample_step);
  message.set_psds(grant->psds);
  message.set_vtk_snapshots(grant->vtk_snapshots);
  return message;
}

Result<std::vector<crush::v1::Event>> events(const std::vector<storage::EventRow>& rows) {
  std::vector<crush::v1::Event> events;
  for (const storage::EventRow& row : rows) {
    crush::v1::Event event;
    if (!event.ParseFromString(row.payload))
      return Error::internal("stored event is corrupt");
    event.set_sequence(row.sequence);
    events.push_back(std::move(event));
  }
  return events;
}

}  // namespace crush::api_convert
