// The read-only calls of JobService: studies, jobs, series, fragments, snapshots and events.
#include <algorithm>
#include <charconv>
#include <set>

#include "crush/scene/stage_plan.h"
#include "crush/scene_io/scene_proto.h"
#include "jobs/job_messages.h"
#include "jobs/job_service.h"
#include "jobs/service_internal.h"
#include "jobs/snapshot_query.h"

namespace crush::jobs {

using crush::v1::Event;
using storage::JobState;
using namespace detail;

namespace {

// Page tokens are decimal numbers this service handed out; anything else is a bad argument.
Result<std::int64_t> parse_page_token(const std::string& token, std::int64_t if_empty) {
  if (token.empty())
    return if_empty;
  std::int64_t value = 0;
  const auto [end, error] = std::from_chars(token.data(), token.data() + token.size(), value);
  if (error != std::errc() || end != token.data() + token.size() || value < 0) {
    return Error::invalid_argument("page_token: not a token from a previous page");
  }
  return value;
}

Result<int> page_size_of(int requested, int default_size, int maximum) {
  if (requested < 0 || requested > maximum) {
    return Error::invalid_argument("page_size: must be in [0, " + std::to_string(maximum) + "]");
  }
  return requested == 0 ? default_size : requested;
}

}  // namespace

Result<crush::v1::Study> JobService::study_message(const storage::StudyRow& row) {
  Result<std::shared_ptr<const StudyScene>> scene = study_scene(row);
  if (!scene)
    return scene.error();
  crush::v1::Study study;
  study.set_name("studies/" + row.id);
  *study.mutable_scene() = (*scene)->scene;
  study.mutable_sweep()->set_field(row.sweep_field);
  for (double v : row.sweep_values)
    study.mutable_sweep()->add_values(v);
  for (const std::string& line : (*scene)->stages)
    study.add_stages(line);
  for (const std::string& line : (*scene)->stages_by_sweep)
    study.add_stages_by_sweep(line);
  study.set_create_time_unix_ms(row.create_time_ms);
  Result<std::vector<storage::JobRow>> jobs = store_.list_jobs(row.id);
  if (!jobs)
    return jobs.error();
  int queued = 0, running = 0, succeeded = 0, failed = 0, cancelled = 0;
  std::int64_t updated = row.update_time_ms;
  std::set<std::uint64_t> seeds;
  for (const storage::JobRow& job : *jobs) {
    seeds.insert(job.seed);
    updated = std::max(updated, job.update_time_ms);
    switch (job.state) {
      case JobState::kQueued:
        ++queued;
        break;
      case JobState::kRunning:
      case JobState::kCancelling:
        ++running;
        break;
      case JobState::kSucceeded:
        ++succeeded;
        break;
      case JobState::kFailed:
        ++failed;
        break;
      case JobState::kCancelled:
        ++cancelled;
        break;
    }
  }
  for (std::uint64_t seed : seeds)
    study.add_seeds(seed);
  study.set_job_count(static_cast<int>(jobs->size()));
  study.set_jobs_succeeded(succeeded);
  study.set_jobs_failed(failed);
  study.set_jobs_cancelled(cancelled);
  study.set_update_time_unix_ms(updated);
  if (running > 0 || (queued > 0 && queued < static_cast<int>(jobs->size()))) {
    study.set_state(crush::v1::RUNNING);
  } else if (queued > 0) {
    study.set_state(crush::v1::QUEUED);
  } else if (failed > 0) {
    study.set_state(crush::v1::FAILED);
  } else if (cancelled > 0) {
    study.set_state(crush::v1::CANCELLED);
  } else {
    study.set_state(crush::v1::SUCCEEDED);
  }
  return study;
}

crush::v1::Job JobService::job_message(const storage::JobRow& row) {
  crush::v1::Job job;
  {
    std::lock_guard lock(mutex_);
    if (const auto it = slurm_jobs_.find(row.study_id + "/" + row.id); it != slurm_jobs_.end())
      job.set_slurm_job(it->second);
  }
  job.set_name("studies/" + row.study_id + "/jobs/" + row.id);
  job.set_seed(row.seed);
  job.set_sweep_value(row.sweep_value);
  job.set_state(static_cast<crush::v1::JobState>(row.state));
  job.set_error(row.error);
  job.set_progress(row.progress);
  job.set_step(row.step);
  job.set_sweep_cap_steps(row.sweep_cap_steps);
  job.set_stop_reason(row.stop_reason);
  job.set_create_time_unix_ms(row.create_time_ms);
  job.set_update_time_unix_ms(row.update_time_ms);
  for (const std::string& warning : row.warnings)
    job.add_warnings(warning);
  return job;
}

Result<crush::v1::Study> JobService::get_study(const std::string& name) {
  Result<std::pair<std::string, std::string>> parsed = parse_name(name);
  if (!parsed)
    return parsed.error();
  if (!parsed->second.empty())
    return Error::invalid_argument("name: a study name, got a job");
  Result<storage::StudyRow> row = store_.get_study(parsed->first);
  if (!row)
    return row.error();
  return study_message(*row);
}

Result<crush::v1::ListStudiesResponse> JobService::list_studies(
    const crush::v1::ListStudiesRequest& request) {
  Result<int> size = page_size_of(request.page_size(), 50, 1000);
  if (!size)
    return size.error();
  const int page_size = *size;
  crush::v1::ListStudiesResponse response;
  // Page tokens are "<create time ms>:<id>" of the last study listed, a position that stays
  // valid when that study is deleted; a bare id (older servers) still works while it exists.
  std::optional<std::int64_t> after_time;
  std::string after = request.page_token();
  if (const std::size_t colon = after.find(':'); colon != std::string::npos) {
    std::int64_t ms = 0;
    const auto [end, error] = std::from_chars(after.data(), after.data() + colon, ms);
    if (error != std::errc() || end != after.data() + colon || after.size() == colon + 1)
      return Error::invalid_argument("page_token: not a token from a previous page");
    after_time = ms;
    after = after.substr(colon + 1);
  }
  std::string next_token;
  // No reply may exceed the 4 MiB message limit: a page also ends when it is nearly full.
  const std::size_t reply_budget = options_.limits.max_reply_bytes;
  bool full = false;
  // Filtering by state happens after reading: keep reading pages until this one is full.
  while (response.studies_size() < page_size && !full) {
    Result<std::vector<storage::StudyRow>> rows =
        after_time ? store_.list_studies_after(page_size, *after_time, after)
                   : store_.list_studies(page_size, after);
    if (!rows && rows.error().code == ErrorCode::kNotFound && !after.empty()) {
      return Error::invalid_argument("page_token: not a token from a previous page");
    }
    if (!rows)
      return rows.error();
    for (const storage::StudyRow& row : *rows) {
      Result<crush::v1::Study> study = study_message(row);
      if (!study)
        return study.error();
      if (request.state_filter() == crush::v1::JOB_STATE_UNSPECIFIED ||
          study->state() == request.state_filter()) {
        if (response.studies_size() > 0 &&
            response.ByteSizeLong() + study->ByteSizeLong() + 16 > reply_budget) {
          full = true;
          break;  // this study starts the next page
        }
        *response.add_studies() = *study;
      }
      after_time = row.create_time_ms;
      after = row.id;
      next_token = std::to_string(row.create_time_ms) + ":" + row.id;
      if (response.studies_size() == page_size)
        break;
    }
    if (!full && static_cast<int>(rows->size()) < page_size) {
      next_token.clear();
      break;
    }
  }
  response.set_next_page_token(next_token);
  return response;
}

Result<crush::v1::Job> JobService::get_job(const std::string& name) {
  Result<std::pair<std::string, std::string>> parsed = parse_name(name);
  if (!parsed)
    return parsed.error();
  if (parsed->second.empty())
    return Error::invalid_argument("name: a job name, got a study");
  Result<storage::JobRow> row = store_.get_job(parsed->first, parsed->second);
  if (!row)
    return row.error();
  return job_message(*row);
}

Result<crush::v1::ListJobsResponse> JobService::list_jobs(
    const crush::v1::ListJobsRequest& request) {
  Result<std::pair<std::string, std::string>> parsed = parse_name(request.parent());
  if (!parsed)
    return Error::invalid_argument("parent: " + parsed.error().message);
  if (!parsed->second.empty()) {
    return Error::invalid_argument("parent: must be studies/{study}, got a job name");
  }
  if (Result<storage::StudyRow> study = store_.get_study(parsed->first); !study)
    return study.error();
  Result<std::vector<storage::JobRow>> rows = store_.list_jobs(parsed->first);
  if (!rows)
    return rows.error();
  Result<int> page_size = page_size_of(request.page_size(), 1000, 10000);
  if (!page_size)
    return page_size.error();
  Result<std::int64_t> token = parse_page_token(request.page_token(), 0);
  if (!token)
    return token.error();
  const std::size_t start = static_cast<std::size_t>(*token);
  crush::v1::ListJobsResponse response;
  for (std::size_t i = start; i < rows->size() && response.jobs_size() < *page_size; ++i) {
    *response.add_jobs() = job_message((*rows)[i]);
  }
  if (start + static_cast<std::size_t>(response.jobs_size()) < rows->size()) {
    response.set_next_page_token(std::to_string(start + response.jobs_size()));
  }
  return response;
}

Result<JobService::WatchTarget> JobService::watch_target(const std::string& name) {
  Result<std::pair<std::string, std::string>> parsed = parse_name(name);
  if (!parsed)
    return parsed.error();
  if (parsed->second.empty()) {
    if (Result<storage::StudyRow> s = store_.get_study(parsed->first); !s)
      return s.error();
  } else {
    if (Result<storage::JobRow> j = store_.get_job(parsed->first, parsed->second); !j) {
      return j.error();
    }
  }
  return WatchTarget{parsed->first, parsed->second};
}

Result<std::vector<Event>> JobService::events_after(const WatchTarget& target,
                                                    std::int64_t after_sequence, int limit) {
  Result<std::vector<storage::EventRow>> rows =
      target.job_id.empty()
          ? store_.events_after(target.study_id, after_sequence, limit)
          : store_.job_events_after(target.study_id, target.job_id, after_sequence, limit);
  if (!rows)
    return rows.error();
  std::vector<Event> events;
  for (const storage::EventRow& row : *rows) {
    Event event;
    if (!event.ParseFromString(row.payload))
      return Error::internal("stored event is corrupt");
    event.set_sequence(row.sequence);
    events.push_back(std::move(event));
  }
  return events;
}

bool JobService::finished(const WatchTarget& target) {
  const auto gone = [](const Error& error) { return error.code == ErrorCode::kNotFound; };
  if (target.job_id.empty()) {
    Result<std::vector<storage::JobRow>> jobs = store_.list_jobs(target.study_id);
    if (!jobs)
      return gone(jobs.error());
    return std::all_of(jobs->begin(), jobs->end(),
                       [](const storage::JobRow& j) { return is_final(j.state); });
  }
  Result<storage::JobRow> job = store_.get_job(target.study_id, target.job_id);
  return job ? is_final(job->state) : gone(job.error());
}

Result<JobService::JobPage> JobService::job_page(const std::string& job_name, int page_size,
                                                 const std::string& page_token,
                                                 std::int64_t token_if_empty) {
  Result<std::pair<std::string, std::string>> parsed = parse_name(job_name);
  if (!parsed || parsed->second.empty()) {
    return Error::invalid_argument("job: must be studies/{study}/jobs/{job}, got '" +
                                   shown(job_name) + "'");
  }
  if (Result<storage::JobRow> job = store_.get_job(parsed->first, parsed->second); !job) {
    return job.error();
  }
  Result<int> size = page_size_of(page_size, 1000, 10000);
  if (!size)
    return size.error();
  Result<std::int64_t> after = parse_page_token(page_token, token_if_empty);
  if (!after)
    return after.error();
  return JobPage{parsed->first, parsed->second, *size, *after};
}

Result<std::vector<storage::VtkSnapshotRow>> JobService::vtk_snapshot_index(
    const std::string& job_name) {
  Result<std::pair<std::string, std::string>> parsed = parse_name(job_name);
  if (!parsed || parsed->second.empty()) {
    return Error::invalid_argument("job: must be studies/{study}/jobs/{job}, got '" +
                                   shown(job_name) + "'");
  }
  return store_.vtk_snapshot_index(parsed->first, parsed->second);
}

Result<storage::VtkSnapshotRow> JobService::vtk_snapshot(const std::string& job_name, int index) {
  Result<std::vector<storage::VtkSnapshotRow>> known = vtk_snapshot_index(job_name);
  if (!known)
    return known.error();
  if (index < 0 || index >= static_cast<int>(known->size())) {
    return Error{ErrorCode::kNotFound,
                 "snapshot: " + job_name + " has " + std::to_string(known->size()) +
                     " snapshots (indices from 0), not " + std::to_string(index)};
  }
  const auto [study_id, job_id] = *parse_name(job_name);
  return store_.vtk_snapshot(study_id, job_id, index);
}

// Whether one more item of `item_bytes` keeps a listing reply within max_reply_bytes; adds it
// to `reply_bytes` if so. The first item always fits (a page has at least one; one item is far
// below the limit). 16 bytes cover the item's tag and length and the page token.
bool JobService::fits_reply(std::size_t& reply_bytes, std::size_t item_bytes, int items) const {
  const std::size_t with_item = reply_bytes + item_bytes + 16;
  if (items > 0 && with_item > options_.limits.max_reply_bytes)
    return false;
  reply_bytes = with_item;
  return true;
}

Result<crush::v1::GetSeriesResponse> JobService::get_series(
    const crush::v1::GetSeriesRequest& request) {
  Result<JobPage> page = job_page(request.job(), request.page_size(), request.page_token(), -1);
  if (!page)
    return page.error();
  const int page_size = page->page_size;
  Result<std::vector<storage::SeriesRow>> rows =
      store_.series(page->study_id, page->job_id, page->after, page_size);
  if (!rows)
    return rows.error();
  crush::v1::GetSeriesResponse response;
  std::size_t bytes = 0;
  for (const storage::SeriesRow& row : *rows) {
    crush::v1::SeriesSample sample = sample_message(row);
    if (!fits_reply(bytes, sample.ByteSizeLong(), response.samples_size())) {
      response.set_next_page_token(std::to_string(response.samples().rbegin()->step()));
      return response;  // this sample starts the next page
    }
    *response.add_samples() = std::move(sample);
  }
  if (static_cast<int>(rows->size()) == page_size) {
    response.set_next_page_token(std::to_string(rows->back().step));
  }
  return response;
}

Result<crush::v1::GetFragmentsResponse> JobService::get_fragments(
    const crush::v1::GetFragmentsRequest& request) {
  Result<JobPage> page = job_page(request.job(), request.page_size(), request.page_token(), 0);
  if (!page)
    return page.error();
  if (Status kept = fragment_table_kept(page->study_id, page->job_id); !kept)
    return kept.error();
  const int page_size = page->page_size;
  Result<std::vector<storage::FragmentRow>> rows = store_.fragments(
      page->study_id, page->job_id, static_cast<std::uint64_t>(page->after), page_size);
  if (!rows)
    return rows.error();
  crush::v1::GetFragmentsResponse response;
  std::size_t bytes = 0;
  for (const storage::FragmentRow& r : *rows) {
    crush::v1::Fragment fragment = fragment_message(r);
    if (!fits_reply(bytes, fragment.ByteSizeLong(), response.fragments_size())) {
      response.set_next_page_token(std::to_string(response.fragments().rbegin()->id()));
      return response;  // this fragment starts the next page
    }
    *response.add_fragments() = std::move(fragment);
  }
  if (static_cast<int>(rows->size()) == page_size) {
    response.set_next_page_token(std::to_string(rows->back().id));
  }
  return response;
}

Status JobService::fragment_table_kept(const std::string& study_id, const std::string& job_id) {
  Result<storage::StudyRow> study = store_.get_study(study_id);
  Result<storage::JobRow> job = store_.get_job(study_id, job_id);
  if (!study)
    return study.error();
  if (!job)
    return job.error();
  Result<std::shared_ptr<const StudyScene>> parsed = study_scene(*study);
  if (!parsed)
    return parsed.error();
  Result<crush::v1::Scene> scene = job_scene(**parsed, *job);
  Result<scene::SceneSpec> spec =
      scene ? scene::from_proto(*scene) : Result<scene::SceneSpec>(scene.error());
  // A job scene that no longer validates has no plan to ask; its job FAILED with that message.
  if (spec && !scene::plan(*spec).fragment_table) {
    return Error{
        ErrorCode::kFailedPrecondition,
        job_label(study_id, job_id) + " keeps no fragment table: its scene " +
            (spec->fracture ? "sets outputs.fragment_table to false" : "has no fracture block")};
  }
  return Status::Ok();
}

Result<StudyJobs> JobService::study_jobs(const std::string& name) {
  Result<std::pair<std::string, std::string>> parsed = parse_name(name);
  if (!parsed)
    return parsed.error();
  const auto& [study_id, job_id] = *parsed;
  Result<storage::StudyRow> study = store_.get_study(study_id);
  if (!study)
    return study.error();
  StudyJobs jobs{study_id, study->sweep_field, study->sweep_values, {}};
  if (job_id.empty()) {
    Result<std::vector<storage::JobRow>> all = store_.list_jobs(study_id);
    if (!all)
      return all.error();
    jobs.jobs = std::move(*all);
  } else {
    Result<storage::JobRow> job = store_.get_job(study_id, job_id);
    if (!job)
      return job.error();
    jobs.jobs.push_back(std::move(*job));
  }
  return jobs;
}

Result<crush::v1::Distribution> JobService::get_distribution(
    const crush::v1::GetDistributionRequest& request) {
  Result<StudyJobs> study = study_jobs(request.name());
  if (!study)
    return study.error();
  const bool whole_study = parse_name(request.name())->second.empty();
  Result<std::vector<storage::PsdRow>> rows =
      whole_study ? store_.study_psds(study->study_id)
                  : store_.psds(study->study_id, study->jobs.front().id);
  if (!rows)
    return rows.error();
  return distribution_of(request, *study, *rows);
}

Result<JobService::NetworkQuery> JobService::network_query(const std::string& name) {
  Result<StudyJobs> study = study_jobs(name);
  if (!study)
    return study.error();
  Result<std::vector<storage::NetworkRow>> rows =
      parse_name(name)->second.empty() ? store_.study_networks(study->study_id)
                                       : store_.networks(study->study_id, study->jobs.front().id);
  if (!rows)
    return rows.error();
  return NetworkQuery{std::move(*study), std::move(*rows)};
}

Result<crush::v1::Anisotropy> JobService::get_anisotropy(
    const crush::v1::GetNetworkRequest& request) {
  Result<NetworkQuery> query = network_query(request.name());
  return query ? anisotropy_of(request, query->study, query->rows)
               : Result<crush::v1::Anisotropy>(query.error());
}

Result<crush::v1::Coordination> JobService::get_coordination(
    const crush::v1::GetNetworkRequest& request) {
  Result<NetworkQuery> query = network_query(request.name());
  return query ? coordination_of(request, query->study, query->rows)
               : Result<crush::v1::Coordination>(query.error());
}

}  // namespace crush::jobs
