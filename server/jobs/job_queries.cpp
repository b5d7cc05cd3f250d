// The read-only calls of JobService: studies, jobs, series, fragments, snapshots and events.
#include <algorithm>
#include <charconv>
#include <set>

#include "crush/scene/stage_plan.h"
#include "crush/scene_io/scene_proto.h"
#include "jobs/job_service.h"
#include "jobs/service_internal.h"
#include "jobs/snapshot_query.h"

namespace crush::jobs {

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

template <typename Item>
std::size_t item_bytes(const ItemBytes<Item>& encoded_bytes, const Item& item) {
  return encoded_bytes ? encoded_bytes(item) : 0;
}

// Whether one more item of `item_bytes` keeps a listing reply within `max_reply_bytes`; adds it
// to `reply_bytes` if so. The first item always fits (a page has at least one; one item is far
// below the limit). 16 bytes cover the item's tag and length and the page token.
bool fits_reply(std::size_t& reply_bytes, std::size_t item_bytes, std::size_t items,
                std::size_t max_reply_bytes) {
  const std::size_t with_item = reply_bytes + item_bytes + 16;
  if (items > 0 && with_item > max_reply_bytes)
    return false;
  reply_bytes = with_item;
  return true;
}

// A page of a job's rows read from the store (at most page_size of them), cut where the reply
// would be too large; the token is that of its last row when more may follow.
template <typename Row, typename TokenOf>
RowPage<Row> row_page(std::vector<Row> rows, int page_size, const ItemBytes<Row>& encoded_bytes,
                      std::size_t max_reply_bytes, TokenOf token_of) {
  RowPage<Row> page;
  const bool more = static_cast<int>(rows.size()) == page_size;
  std::size_t bytes = 0;
  for (Row& row : rows) {
    if (!fits_reply(bytes, item_bytes(encoded_bytes, row), page.rows.size(), max_reply_bytes)) {
      page.next_page_token = token_of(page.rows.back());
      return page;  // this row starts the next page
    }
    page.rows.push_back(std::move(row));
  }
  if (more)
    page.next_page_token = token_of(page.rows.back());
  return page;
}

}  // namespace

Result<StudyInfo> JobService::study_info(const storage::StudyRow& row) {
  Result<std::shared_ptr<const StudyScene>> scene = study_scene(row);
  if (!scene)
    return scene.error();
  Result<std::vector<storage::JobRow>> jobs = store_.list_jobs(row.id);
  if (!jobs)
    return jobs.error();
  StudyInfo study;
  study.row = row;
  study.scene = std::move(*scene);
  int queued = 0, running = 0;
  study.update_time_ms = row.update_time_ms;
  std::set<std::uint64_t> seeds;
  for (const storage::JobRow& job : *jobs) {
    seeds.insert(job.seed);
    study.update_time_ms = std::max(study.update_time_ms, job.update_time_ms);
    switch (job.state) {
      case JobState::kQueued:
        ++queued;
        break;
      case JobState::kRunning:
      case JobState::kCancelling:
        ++running;
        break;
      case JobState::kSucceeded:
        ++study.jobs_succeeded;
        break;
      case JobState::kFailed:
        ++study.jobs_failed;
        break;
      case JobState::kCancelled:
        ++study.jobs_cancelled;
        break;
    }
  }
  study.seeds.assign(seeds.begin(), seeds.end());
  study.job_count = static_cast<int>(jobs->size());
  if (running > 0 || (queued > 0 && queued < study.job_count)) {
    study.state = JobState::kRunning;
  } else if (queued > 0) {
    study.state = JobState::kQueued;
  } else if (study.jobs_failed > 0) {
    study.state = JobState::kFailed;
  } else if (study.jobs_cancelled > 0) {
    study.state = JobState::kCancelled;
  } else {
    study.state = JobState::kSucceeded;
  }
  return study;
}

JobInfo JobService::job_info(const storage::JobRow& row) {
  JobInfo job{row, ""};
  std::lock_guard lock(mutex_);
  if (const auto it = slurm_jobs_.find(row.study_id + "/" + row.id); it != slurm_jobs_.end())
    job.slurm_job = it->second;
  return job;
}

Result<StudyInfo> JobService::get_study(const std::string& name) {
  Result<std::pair<std::string, std::string>> parsed = parse_name(name);
  if (!parsed)
    return parsed.error();
  if (!parsed->second.empty())
    return Error::invalid_argument("name: a study name, got a job");
  Result<storage::StudyRow> row = store_.get_study(parsed->first);
  if (!row)
    return row.error();
  return study_info(*row);
}

Result<StudyPage> JobService::list_studies(const StudyListQuery& query) {
  Result<int> size = page_size_of(query.page_size, 50, 1000);
  if (!size)
    return size.error();
  const int page_size = *size;
  StudyPage page;
  // Page tokens are "<create time ms>:<id>" of the last study listed, a position that stays
  // valid when that study is deleted; a bare id (older servers) still works while it exists.
  std::optional<std::int64_t> after_time;
  std::string after = query.page_token;
  if (const std::size_t colon = after.find(':'); colon != std::string::npos) {
    std::int64_t ms = 0;
    const auto [end, error] = std::from_chars(after.data(), after.data() + colon, ms);
    if (error != std::errc() || end != after.data() + colon || after.size() == colon + 1)
      return Error::invalid_argument("page_token: not a token from a previous page");
    after_time = ms;
    after = after.substr(colon + 1);
  }
  std::size_t bytes = 0;
  bool full = false;
  // Filtering by state happens after reading: keep reading pages until this one is full.
  while (static_cast<int>(page.studies.size()) < page_size && !full) {
    Result<std::vector<storage::StudyRow>> rows =
        after_time ? store_.list_studies_after(page_size, *after_time, after)
                   : store_.list_studies(page_size, after);
    if (!rows && rows.error().code == ErrorCode::kNotFound && !after.empty()) {
      return Error::invalid_argument("page_token: not a token from a previous page");
    }
    if (!rows)
      return rows.error();
    for (const storage::StudyRow& row : *rows) {
      Result<StudyInfo> study = study_info(row);
      if (!study)
        return study.error();
      if (!query.state_filter || study->state == *query.state_filter) {
        if (!fits_reply(bytes, item_bytes(query.encoded_bytes, *study), page.studies.size(),
                        options_.limits.max_reply_bytes)) {
          full = true;
          break;  // this study starts the next page
        }
        page.studies.push_back(std::move(*study));
      }
      after_time = row.create_time_ms;
      after = row.id;
      page.next_page_token = std::to_string(row.create_time_ms) + ":" + row.id;
      if (static_cast<int>(page.studies.size()) == page_size)
        break;
    }
    if (!full && static_cast<int>(rows->size()) < page_size) {
      page.next_page_token.clear();
      break;
    }
  }
  return page;
}

Result<JobInfo> JobService::get_job(const std::string& name) {
  Result<std::pair<std::string, std::string>> parsed = parse_name(name);
  if (!parsed)
    return parsed.error();
  if (parsed->second.empty())
    return Error::invalid_argument("name: a job name, got a study");
  Result<storage::JobRow> row = store_.get_job(parsed->first, parsed->second);
  if (!row)
    return row.error();
  return job_info(*row);
}

Result<JobList> JobService::list_jobs(const JobListQuery& query) {
  Result<std::pair<std::string, std::string>> parsed = parse_name(query.parent);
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
  Result<int> page_size = page_size_of(query.page_size, 1000, 10000);
  if (!page_size)
    return page_size.error();
  Result<std::int64_t> token = parse_page_token(query.page_token, 0);
  if (!token)
    return token.error();
  const std::size_t start = static_cast<std::size_t>(*token);
  JobList list;
  for (std::size_t i = start; i < rows->size() && static_cast<int>(list.jobs.size()) < *page_size;
       ++i) {
    list.jobs.push_back(job_info((*rows)[i]));
  }
  if (start + list.jobs.size() < rows->size())
    list.next_page_token = std::to_string(start + list.jobs.size());
  return list;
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

Result<std::vector<storage::EventRow>> JobService::events_after(const WatchTarget& target,
                                                                std::int64_t after_sequence,
                                                                int limit) {
  return target.job_id.empty()
             ? store_.events_after(target.study_id, after_sequence, limit)
             : store_.job_events_after(target.study_id, target.job_id, after_sequence, limit);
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

Result<SeriesPage> JobService::get_series(const SeriesQuery& query) {
  Result<JobPage> page = job_page(query.job, query.page_size, query.page_token, -1);
  if (!page)
    return page.error();
  Result<std::vector<storage::SeriesRow>> rows =
      store_.series(page->study_id, page->job_id, page->after, page->page_size);
  if (!rows)
    return rows.error();
  return row_page(std::move(*rows), page->page_size, query.encoded_bytes,
                  options_.limits.max_reply_bytes,
                  [](const storage::SeriesRow& row) { return std::to_string(row.step); });
}

Result<FragmentPage> JobService::get_fragments(const FragmentQuery& query) {
  Result<JobPage> page = job_page(query.job, query.page_size, query.page_token, 0);
  if (!page)
    return page.error();
  if (Status kept = fragment_table_kept(page->study_id, page->job_id); !kept)
    return kept.error();
  Result<std::vector<storage::FragmentRow>> rows = store_.fragments(
      page->study_id, page->job_id, static_cast<std::uint64_t>(page->after), page->page_size);
  if (!rows)
    return rows.error();
  return row_page(std::move(*rows), page->page_size, query.encoded_bytes,
                  options_.limits.max_reply_bytes,
                  [](const storage::FragmentRow& row) { return std::to_string(row.id); });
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

Result<JobService::PsdRows> JobService::psd_rows(const std::string& name) {
  Result<StudyJobs> study = study_jobs(name);
  if (!study)
    return study.error();
  Result<std::vector<storage::PsdRow>> rows =
      parse_name(name)->second.empty() ? store_.study_psds(study->study_id)
                                       : store_.psds(study->study_id, study->jobs.front().id);
  if (!rows)
    return rows.error();
  return PsdRows{std::move(*study), std::move(*rows)};
}

Result<DistributionAnswer> JobService::get_distribution(const DistributionQuery& query) {
  Result<PsdRows> rows = psd_rows(query.name);
  return rows ? distribution_of(query, rows->study, rows->rows)
              : Result<DistributionAnswer>(rows.error());
}

Result<CollapseAnswer> JobService::get_collapse(const CollapseQuery& query) {
  Result<PsdRows> rows = psd_rows(query.name);
  return rows ? collapse_of(query, rows->study, rows->rows) : Result<CollapseAnswer>(rows.error());
}

Result<JobService::NetworkRows> JobService::network_rows(const std::string& name) {
  Result<StudyJobs> study = study_jobs(name);
  if (!study)
    return study.error();
  Result<std::vector<storage::NetworkRow>> rows =
      parse_name(name)->second.empty() ? store_.study_networks(study->study_id)
                                       : store_.networks(study->study_id, study->jobs.front().id);
  if (!rows)
    return rows.error();
  return NetworkRows{std::move(*study), std::move(*rows)};
}

Result<NetworkAnswer> JobService::get_anisotropy(const NetworkQuery& query) {
  Result<NetworkRows> rows = network_rows(query.name);
  return rows ? anisotropy_of(query, rows->study, rows->rows) : Result<NetworkAnswer>(rows.error());
}

Result<NetworkAnswer> JobService::get_coordination(const NetworkQuery& query) {
  Result<NetworkRows> rows = network_rows(query.name);
  return rows ? coordination_of(query, rows->study, rows->rows)
              : Result<NetworkAnswer>(rows.error());
}

}  // namespace crush::jobs
