#include "jobs/job_service.h"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <limits>
#include <new>
#include <random>
#include <sstream>

#include <google/protobuf/util/json_util.h>

#include "crush/analysis/analysis.h"
#include "crush/output/vtk_snapshot.h"
#include "crush/scene/run_report.h"
#include "crush/scene/scene_field.h"
#include "crush/scene_io/scene_proto.h"
#include "crush/scene/simulation.h"
#include "jobs/job_messages.h"
#include "jobs/snapshot_query.h"

namespace crush::jobs {
namespace {

using crush::v1::Event;
using storage::JobState;

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// What the job's row says of the run so far: its step and the steps that ended at the sweep cap.
void record_run(storage::JobRow& job, const scene::Simulation& sim) {
  job.step = sim.current().step;
  job.sweep_cap_steps = sim.sweep_cap_steps();
}

// `digits` random hex digits, always that many (a leading zero digit made 1 id in 16 shorter).
std::string random_hex(int digits) {
  static std::mutex mutex;
  static std::mt19937_64 generator{std::random_device{}()};
  std::lock_guard lock(mutex);
  std::ostringstream id;
  id << std::hex << std::setw(digits) << std::setfill('0')
     << (generator() & ((std::uint64_t{1} << (4 * digits)) - 1));
  return id.str();
}

std::string new_study_id() {
  return random_hex(12);
}

std::string new_lease_id() {
  return random_hex(15);
}

// The deadline of an in-process worker's lease: none (see job_service.h, "Leases").
constexpr std::int64_t kLocalLeaseExpiry = std::numeric_limits<std::int64_t>::max();

bool is_final(JobState state) {
  return state == JobState::kSucceeded || state == JobState::kFailed ||
         state == JobState::kCancelled;
}

std::string to_json(const google::protobuf::Message& message) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = false;
  (void)google::protobuf::util::MessageToJsonString(message, &json, options);
  return json;
}

// The scene with a number set at a dotted path ("material.grainFriction"), by the one
// set_scene_field (scene_field.h); the number is written so that it reads back exactly.
Result<crush::v1::Scene> with_field(const crush::v1::Scene& scene, const std::string& path,
                                    double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", value);
  crush::v1::Scene result = scene;
  if (Status set = scene::set_scene_field(result, path, text); !set)
    return Error::invalid_argument("sweep.field: " + set.error().message);
  return result;
}

// The stage plan (stage_plan.h) of the study's scene, and of each sweep value that changes it.
void add_stages(crush::v1::Study& study) {
  Result<scene::SceneSpec> spec = scene::from_proto(study.scene());
  if (!spec)
    return;  // a stored scene was validated when its study was created
  const scene::StagePlan base = scene::plan(*spec);
  for (std::string& entry : scene::describe(base))
    study.add_stages(std::move(entry));
  for (double value : study.sweep().values()) {
    Result<crush::v1::Scene> swept = with_field(study.scene(), study.sweep().field(), value);
    Result<scene::SceneSpec> swept_spec =
        swept ? scene::from_proto(*swept) : Result<scene::SceneSpec>(swept.error());
    if (!swept_spec || scene::plan(*swept_spec) == base)
      continue;
    std::ostringstream line;
    line << study.sweep().field() << " = " << value << ": "
         << scene::describe_line(scene::plan(*swept_spec));
    study.add_stages_by_sweep(line.str());
  }
}

// The scene one job of a study runs: the study's scene with the job's seed and sweep value.
Result<crush::v1::Scene> job_scene(const storage::StudyRow& study, const storage::JobRow& job) {
  crush::v1::Scene scene;
  (void)google::protobuf::util::JsonStringToMessage(study.scene_json, &scene);
  scene.set_seed(job.seed);
  if (study.sweep_field.empty())
    return scene;
  return with_field(scene, study.sweep_field, job.sweep_value);
}

// A stored scene is sent back whole in every Study: 1 MiB each keeps a Study far below the
// 4 MiB message limit.
constexpr std::size_t kMaxSceneBytes = 1024 * 1024;
// Builds of one job that may start and never return (the process died in them) before the
// job is FAILED instead of built again (docs/reliability.md).
constexpr std::int64_t kMaxBuildAttempts = 3;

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

// A caller's name as echoed in an error: at most 64 characters, so a huge name cannot make
// the reply exceed the metadata limit.
std::string shown(const std::string& name) {
  return name.size() <= 64
             ? name
             : name.substr(0, 64) + "... (" + std::to_string(name.size()) + " characters)";
}

Result<std::pair<std::string, std::string>> parse_name(const std::string& name) {
  const std::string prefix = "studies/";
  if (name.rfind(prefix, 0) != 0 || name.size() == prefix.size()) {
    return Error::invalid_argument(
        "name: must be studies/{study} or studies/{study}/jobs/{job}, got '" + shown(name) + "'");
  }
  const std::string rest = name.substr(prefix.size());
  const std::size_t slash = rest.find('/');
  if (slash == std::string::npos)
    return std::pair{rest, std::string()};
  const std::string jobs = "/jobs/";
  if (rest.compare(slash, jobs.size(), jobs) != 0 || rest.size() == slash + jobs.size() ||
      rest.find('/', slash + jobs.size()) != std::string::npos) {
    return Error::invalid_argument("name: must be studies/{study}/jobs/{job}, got '" + shown(name) +
                                   "'");
  }
  return std::pair{rest.substr(0, slash), rest.substr(slash + jobs.size())};
}

JobService::JobService(storage::Store& store, ServiceOptions options)
    : store_(store),
      options_(std::move(options)),
      log_(options_.logger ? options_.logger : spdlog::default_logger()) {}

Result<std::unique_ptr<JobService>> JobService::start(storage::Store& store,
                                                      ServiceOptions options) {
  if (options.workers < (options.remote_workers ? 0 : 1))
    return Error::invalid_argument(options.remote_workers ? "workers: must be >= 0"
                                                          : "workers: must be >= 1");
  if (!(options.lease_seconds > 0.0))
    return Error::invalid_argument("lease_seconds: must be > 0");
  std::unique_ptr<JobService> service(new JobService(store, std::move(options)));
  if (Status recovered = service->recover(); !recovered)
    return recovered.error();
  for (int w = 0; w < service->options_.workers; ++w) {
    service->workers_.emplace_back([raw = service.get()] { raw->worker_loop(); });
  }
  service->lease_reaper_ = std::thread([raw = service.get()] { raw->reap_expired_leases(); });
  return service;
}

JobService::~JobService() {
  drain();
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  work_available_.notify_all();
  for (std::thread& worker : workers_)
    worker.join();
  if (lease_reaper_.joinable())  // not started when recover() failed
    lease_reaper_.join();
}

// Queued jobs run again; interrupted ones (running or cancelling when the server stopped)
// resume from their checkpoints.
Status JobService::recover() {
  if (Status released = store_.release_local_leases(); !released)
    return released.error();
  // Jobs leased to `crushd work` processes stay theirs: a live worker goes on renewing and
  // reporting; one that does not loses the job at the deadline (reap_expired_leases).
  Result<std::vector<storage::JobLease>> leases = store_.leases();
  if (!leases)
    return leases.error();
  std::set<std::string> leased;
  for (const storage::JobLease& lease : *leases)
    leased.insert(lease.study_id + "/" + lease.job_id);
  Result<std::vector<storage::JobRow>> pending =
      store_.jobs_in_states({JobState::kQueued, JobState::kRunning, JobState::kCancelling});
  if (!pending)
    return pending.error();
  {
    std::lock_guard lock(mutex_);
    for (const storage::JobRow& job : *pending) {
      if (leased.count(job.study_id + "/" + job.id) == 0)
        queue_.push_back({job.study_id, job.id});
    }
  }
  const std::int64_t grace = now_ms() + static_cast<std::int64_t>(options_.lease_seconds * 1000.0);
  for (storage::JobLease lease : *leases) {
    lease.expiry_ms = std::max(lease.expiry_ms, grace);  // time to reach the new server
    if (!adopt(lease, "", ""))
      log_->info("job studies/{}/jobs/{}: its lease was not taken over", lease.study_id,
                 lease.job_id);
  }
  return Status::Ok();
}

Result<crush::v1::Study> JobService::create_study(const crush::v1::CreateStudyRequest& request) {
  if (draining_)
    return Error{ErrorCode::kFailedPrecondition, "server is shutting down"};
  const ServiceLimits& limits = options_.limits;
  // Cheap checks first: the job count needs only the request's sizes, the scene a validation
  // (explicit grains are hulled), and every sweep value a full copy of the scene.
  {
    const std::size_t seed_count =
        request.seeds_size() > 0 ? static_cast<std::size_t>(request.seeds_size())
                                 : static_cast<std::size_t>(std::max(1, request.realizations()));
    const std::size_t count =
        seed_count *
        std::max<std::size_t>(1, static_cast<std::size_t>(request.sweep().values_size()));
    if (count > static_cast<std::size_t>(limits.max_jobs_per_study)) {
      return Error::invalid_argument("jobs per study: at most " +
                                     std::to_string(limits.max_jobs_per_study) + ", asked for " +
                                     std::to_string(count));
    }
  }
  if (const std::size_t bytes = request.scene().ByteSizeLong(); bytes > kMaxSceneBytes) {
    return Error{ErrorCode::kResourceExhausted, "scene: at most " + std::to_string(kMaxSceneBytes) +
                                                    " bytes, got " + std::to_string(bytes)};
  }
  Result<scene::SceneSpec> spec = scene::from_proto(request.scene());
  if (!spec)
    return Error{spec.error().code, "scene." + spec.error().message};
  if (spec->grains.count > limits.max_grains) {
    return Error{ErrorCode::kResourceExhausted, "scene.grains.count: this server runs at most " +
                                                    std::to_string(limits.max_grains) + " grains"};
  }
  std::vector<std::uint64_t> seeds(request.seeds().begin(), request.seeds().end());
  if (seeds.empty()) {
    const int realizations = request.realizations() == 0 ? 1 : request.realizations();
    if (realizations < 1 || realizations > limits.max_realizations) {
      return Error::invalid_argument("realizations: must be in [1, " +
                                     std::to_string(limits.max_realizations) + "], got " +
                                     std::to_string(request.realizations()));
    }
    for (int r = 0; r < realizations; ++r)
      seeds.push_back(request.scene().seed() + r);
  } else if (static_cast<int>(seeds.size()) > limits.max_realizations) {
    return Error::invalid_argument("seeds: at most " + std::to_string(limits.max_realizations));
  }
  std::vector<double> sweep_values(request.sweep().values().begin(),
                                   request.sweep().values().end());
  if (!request.sweep().field().empty() && sweep_values.empty()) {
    return Error::invalid_argument("sweep.values: at least one value for sweep.field");
  }
  for (double value : sweep_values) {
    Result<crush::v1::Scene> swept = with_field(request.scene(), request.sweep().field(), value);
    if (!swept)
      return swept.error();
    Result<scene::SceneSpec> swept_spec = scene::from_proto(*swept);
    if (!swept_spec) {
      return Error{swept_spec.error().code, "sweep value " + std::to_string(value) + ": scene." +
                                                swept_spec.error().message};
    }
  }
  const std::size_t job_count = seeds.size() * std::max<std::size_t>(1, sweep_values.size());
  if (static_cast<int>(job_count) > limits.max_jobs_per_study) {
    return Error::invalid_argument("jobs per study: at most " +
                                   std::to_string(limits.max_jobs_per_study) + ", asked for " +
                                   std::to_string(job_count));
  }
  {
    std::lock_guard lock(mutex_);
    if (static_cast<int>(queue_.size() + job_count) > limits.max_queued_jobs) {
      return Error{ErrorCode::kResourceExhausted,
                   "queue: at most " + std::to_string(limits.max_queued_jobs) + " queued jobs; " +
                       std::to_string(queue_.size()) + " are waiting"};
    }
  }
  const std::int64_t now = now_ms();
  storage::StudyRow study;
  study.id = new_study_id();
  study.scene_json = to_json(request.scene());
  study.request_id = request.request_id();
  study.sweep_field = request.sweep().field();
  study.sweep_values = sweep_values;
  study.create_time_ms = study.update_time_ms = now;
  std::vector<storage::JobRow> jobs;
  for (std::size_t v = 0; v < std::max<std::size_t>(1, sweep_values.size()); ++v) {
    for (std::uint64_t seed : seeds) {
      storage::JobRow job;
      job.study_id = study.id;
      job.id = std::to_string(jobs.size());
      job.seed = seed;
      job.sweep_value = sweep_values.empty() ? 0.0 : sweep_values[v];
      job.state = JobState::kQueued;
      job.create_time_ms = job.update_time_ms = now;
      jobs.push_back(job);
    }
  }
  Result<storage::StudyRow> created = store_.create_study(study, jobs);
  if (!created)
    return created.error();
  if (created->id == study.id) {  // new (not an idempotent repeat)
    for (const storage::JobRow& job : jobs) {
      Event event;
      event.set_state(crush::v1::QUEUED);
      if (Status s = emit(study.id, job.id, event); !s)
        return s.error();
    }
    {
      std::lock_guard lock(mutex_);
      for (const storage::JobRow& job : jobs)
        queue_.push_back({job.study_id, job.id});
    }
    work_available_.notify_all();
    log_->info("study studies/{} created: {} jobs ({} seeds x {} sweep values), scene '{}'",
               study.id, jobs.size(), seeds.size(), std::max<std::size_t>(1, sweep_values.size()),
               request.scene().name());
  }
  return study_message(*created);
}

Result<crush::v1::Study> JobService::study_message(const storage::StudyRow& row) {
  crush::v1::Study study;
  study.set_name("studies/" + row.id);
  google::protobuf::util::JsonParseOptions options;
  (void)google::protobuf::util::JsonStringToMessage(row.scene_json, study.mutable_scene(), options);
  study.mutable_sweep()->set_field(row.sweep_field);
  for (double v : row.sweep_values)
    study.mutable_sweep()->add_values(v);
  add_stages(study);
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

Result<crush::v1::Study> JobService::cancel_study(const std::string& name) {
  Result<crush::v1::Study> study = get_study(name);
  if (!study)
    return study.error();
  const std::string study_id = parse_name(name)->first;
  if (study->state() == crush::v1::SUCCEEDED || study->state() == crush::v1::FAILED ||
      study->state() == crush::v1::CANCELLED) {
    return Error{ErrorCode::kFailedPrecondition,
                 name + " is already finished (" + crush::v1::JobState_Name(study->state()) + ")"};
  }
  Result<std::vector<storage::JobRow>> jobs = store_.list_jobs(study_id);
  if (!jobs)
    return jobs.error();
  for (storage::JobRow job : *jobs) {
    if (is_final(job.state) || job.state == JobState::kCancelling)
      continue;
    std::shared_ptr<RunningJob> running;
    {
      std::lock_guard lock(mutex_);
      const auto it = running_.find(study_id + "/" + job.id);
      if (it != running_.end())
        running = it->second;
      if (!running) {  // still queued: cancel at once
        queue_.erase(std::remove_if(queue_.begin(), queue_.end(),
                                    [&](const QueuedJob& q) {
                                      return q.study_id == study_id && q.job_id == job.id;
                                    }),
                     queue_.end());
      }
    }
    job.state = running ? JobState::kCancelling : JobState::kCancelled;
    job.update_time_ms = now_ms();
    log_->info("job studies/{}/jobs/{} {}", study_id, job.id,
               running ? "CANCELLING (it stops between steps)" : "CANCELLED while queued");
    Event event;  // the event first, then the row (see run_job's finish)
    event.set_state(static_cast<crush::v1::JobState>(job.state));
    if (Status s = emit(study_id, job.id, event); !s)
      return s.error();
    if (Status s = store_.update_job(job); !s)
      return s.error();
    notify(study_id);
    if (running)
      running->cancel = true;
  }
  if (options_.study_cancelled)
    options_.study_cancelled(study_id);  // e.g. scancel of its Slurm tasks
  return get_study(name);
}

Status JobService::delete_study(const std::string& name) {
  Result<crush::v1::Study> study = get_study(name);
  if (!study)
    return study.error();
  if (study->state() == crush::v1::QUEUED || study->state() == crush::v1::RUNNING) {
    return Error{ErrorCode::kFailedPrecondition, name + " is not finished; cancel it first"};
  }
  return store_.delete_study(parse_name(name)->first);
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
  if (target.job_id.empty()) {
    Result<std::vector<storage::JobRow>> jobs = store_.list_jobs(target.study_id);
    if (!jobs)
      return true;  // deleted
    return std::all_of(jobs->begin(), jobs->end(),
                       [](const storage::JobRow& j) { return is_final(j.state); });
  }
  Result<storage::JobRow> job = store_.get_job(target.study_id, target.job_id);
  return !job || is_final(job->state);
}

std::uint64_t JobService::subscribe(const std::string& study_id, std::function<void()> notify) {
  std::lock_guard lock(subscribers_mutex_);
  const std::uint64_t id = next_subscription_++;
  subscribers_[id] = {study_id, std::move(notify)};
  return id;
}

void JobService::unsubscribe(std::uint64_t subscription) {
  std::lock_guard lock(subscribers_mutex_);
  subscribers_.erase(subscription);
}

std::map<std::string, int> JobService::queued_by_study() {
  std::lock_guard lock(mutex_);
  std::map<std::string, int> queued;
  for (const QueuedJob& job : queue_)
    ++queued[job.study_id];
  return queued;
}

ServiceStatus JobService::status() {
  ServiceStatus status;
  {
    std::lock_guard lock(mutex_);
    status.queued = static_cast<int>(queue_.size());
    for (const auto& [key, running] : running_) {
      if (running->final)
        continue;
      RunningJobStatus job;
      const std::size_t slash = key.find('/');
      job.study_id = key.substr(0, slash);
      job.job_id = key.substr(slash + 1);
      std::lock_guard latest(running->latest_mutex);
      job.progress = running->progress;
      job.sample = running->latest;
      status.running.push_back(std::move(job));
    }
  }
  std::lock_guard lock(subscribers_mutex_);
  status.watchers = static_cast<int>(subscribers_.size());
  return status;
}

void JobService::notify(const std::string& study_id) {
  std::lock_guard lock(subscribers_mutex_);
  for (const auto& [id, subscriber] : subscribers_) {
    if (subscriber.first == study_id)
      subscriber.second();
  }
}

Status JobService::emit(const std::string& study_id, const std::string& job_id, Event event) {
  return emit_all(study_id, job_id, {std::move(event)});
}

Status JobService::emit_all(const std::string& study_id, const std::string& job_id,
                            std::vector<Event> events) {
  std::vector<storage::EventRow> rows;
  const std::int64_t now = now_ms();
  for (Event& event : events) {
    event.set_job("studies/" + study_id + "/jobs/" + job_id);
    event.set_time_unix_ms(now);
    storage::EventRow& row = rows.emplace_back();
    row.study_id = study_id;
    row.job_id = job_id;
    row.time_ms = now;
    row.kind = static_cast<int>(event.payload_case());
    row.payload = event.SerializeAsString();
  }
  {
    std::lock_guard lock(emit_mutex_);
    Result<std::vector<std::int64_t>> sequences = store_.append_events(std::move(rows));
    if (!sequences)
      return sequences.error();
  }
  notify(study_id);  // persisted first, then announced
  return Status::Ok();
}

std::optional<std::string> JobService::store_fault() const {
  std::lock_guard lock(fault_mutex_);
  return store_fault_;
}

bool JobService::persist(const RunningJob& running, bool final,
                         const std::function<Status()>& write) {
  for (bool waited = false;; waited = true) {
    const Status written = write();
    if (written) {
      if (waited) {
        std::lock_guard lock(fault_mutex_);
        if (store_fault_) {
          log_->info("the store writes again; paused jobs resume");
          store_fault_.reset();
        }
      }
      return true;
    }
    {
      std::lock_guard lock(fault_mutex_);
      if (!store_fault_) {
        log_->warn(
            "store write failed ({}); running jobs pause and retry every {} s, health is "
            "NOT_SERVING until it writes again",
            written.error().message, kStoreRetrySeconds);
      }
      store_fault_ = written.error().message;
    }
    // Wait, still answering a drain (and, for writes that are not final, a cancel) promptly.
    const auto until =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(kStoreRetrySeconds);
    while (std::chrono::steady_clock::now() < until) {
      if (running.stop_for_drain || (!final && running.cancel))
        return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
}

void JobService::worker_loop() {
  while (true) {
    QueuedJob job;
    {
      std::unique_lock lock(mutex_);
      work_available_.wait(lock, [&] { return stopping_ || (!draining_ && !queue_.empty()); });
      if (stopping_ || draining_)
        return;
      job = queue_.front();
      queue_.pop_front();
    }
    run_job(job);
  }
}

void JobService::finish(RunningJob& running, storage::JobRow job, JobState state,
                        const std::string& error) {
  // The final events are persisted before the job row says it is final: a watcher ends its
  // stream once the job is final and it has sent every event, so the order matters.
  // Final writes wait out a store fault (see persist); only a drain gives up on them, and
  // then the job resumes on the next start.
  const std::string label = "studies/" + running.study_id + "/jobs/" + running.job_id;
  Event event;
  if (!error.empty()) {
    event.set_error(error);
    if (!persist(running, true, [&] { return emit(running.study_id, running.job_id, event); }))
      return;
  }
  event.set_state(static_cast<crush::v1::JobState>(state));
  if (!persist(running, true, [&] { return emit(running.study_id, running.job_id, event); }))
    return;
  job.state = state;
  job.error = error;
  job.update_time_ms = now_ms();
  if (state == JobState::kSucceeded)
    job.progress = 1.0;
  const double seconds = wall_seconds() - running.started;
  if (state == JobState::kFailed) {
    log_->warn("job {} FAILED after {:.1f} s at step {}: {}", label, seconds, job.step, error);
  } else {
    log_->info("job {} {} after {:.1f} s at step {}{}", label,
               crush::v1::JobState_Name(static_cast<crush::v1::JobState>(state)), seconds,
               job.step, job.stop_reason.empty() ? "" : ", stop reason " + job.stop_reason);
  }
  if (persist(running, true, [&] { return store_.update_job(job); }))
    running.final = true;
  else
    log_->warn("job {}: drained before its final state was stored; it runs again", label);
  notify(running.study_id);
}

void JobService::stop_now(RunningJob& running, const storage::JobRow& job) {
  if (running.cancel && !running.stop_for_drain)
    finish(running, job, JobState::kCancelled, "");
}

std::optional<JobService::JobStart> JobService::begin_job(RunningJob& running,
                                                          storage::JobLease wanted) {
  const std::string label = "studies/" + running.study_id + "/jobs/" + running.job_id;
  Result<storage::JobRow> row = store_.get_job(running.study_id, running.job_id);
  Result<storage::StudyRow> study = store_.get_study(running.study_id);
  if (!row || !study)  // deleted meanwhile
    return std::nullopt;
  // The lease first; a store that cannot write is waited out like any write of a running job,
  // a refusal (leased to a live `crushd work`, finished meanwhile) is final.
  Result<storage::JobLease> claimed = Error::internal("not claimed");
  if (!persist(running, false, [&]() -> Status {
        claimed = store_.claim_job(wanted, now_ms());
        const bool refused = !claimed && (claimed.error().code == ErrorCode::kFailedPrecondition ||
                                          claimed.error().code == ErrorCode::kNotFound);
        return claimed || refused ? Status::Ok() : Status(claimed.error());
      })) {
    return std::nullopt;
  }
  if (!claimed) {
    log_->warn("job {} is not run: {}", label, claimed.error().message);
    return std::nullopt;
  }
  JobStart start{*claimed, *row, {}, {}};
  storage::JobRow& job = start.job;
  if (job.state == JobState::kCancelling || job.state == JobState::kCancelled) {
    if (job.state == JobState::kCancelling)
      finish(running, job, JobState::kCancelled, "");
    release(start.lease);
    return std::nullopt;
  }
  Result<crush::v1::Scene> scene = job_scene(*study, job);
  if (!scene) {
    finish(running, job, JobState::kFailed, scene.error().message);
    release(start.lease);
    return std::nullopt;
  }
  start.scene = std::move(scene).value();
  Result<scene::SceneSpec> spec = scene::from_proto(start.scene);
  if (!spec) {
    finish(running, job, JobState::kFailed, spec.error().message);
    release(start.lease);
    return std::nullopt;
  }
  start.spec = std::move(spec).value();
  // RUNNING before the grains are built: building takes seconds for a large scene, and a
  // cancel or a drain must reach it there (checked between grains).
  if (job.state != JobState::kRunning) {
    log_->info("job {} RUNNING after {:.1f} s queued (seed {}{}){}", label,
               static_cast<double>(now_ms() - job.create_time_ms) / 1000.0, job.seed,
               study->sweep_field.empty()
                   ? std::string()
                   : ", " + study->sweep_field + " = " + std::to_string(job.sweep_value),
               wanted.remote ? ", leased to " + wanted.holder : std::string());
    job.state = JobState::kRunning;
    job.update_time_ms = now_ms();
    Event event;
    event.set_state(crush::v1::RUNNING);
    if (!persist(running, false, [&] { return store_.update_job(job); }) ||
        !persist(running, false, [&] { return emit(running.study_id, running.job_id, event); })) {
      stop_now(running, job);
      release(start.lease);
      return std::nullopt;
    }
  }
  running.recorded = resume_point(running.study_id, running.job_id, start.spec);
  return start;
}

void JobService::release(const storage::JobLease& lease) {
  if (Status released = store_.release_lease(lease.study_id, lease.job_id, lease.lease_id);
      !released) {
    log_->warn("job studies/{}/jobs/{}: its lease stays until it expires or the next start: {}",
               lease.study_id, lease.job_id, released.error().message);
  }
}

// What was recorded is what the job's events say (a series row may have been written without
// its event when the server died in between; the row is rewritten on the way).
ResumePoint JobService::resume_point(const std::string& study_id, const std::string& job_id,
                                     const scene::SceneSpec& spec) {
  ResumePoint point;
  for (std::int64_t after = 0;;) {
    Result<std::vector<storage::EventRow>> page =
        store_.job_events_after(study_id, job_id, after, 10000);
    if (!page || page->empty())
      break;
    for (const storage::EventRow& stored : *page) {
      Event past;
      if (!past.ParseFromString(stored.payload))
        continue;
      if (past.has_sample())
        point.last_sample_step = std::max(point.last_sample_step, past.sample().step());
      if (past.has_psd())
        ++point.psds;
      if (past.payload_case() == Event::kFractureCount)
        point.fracture_count = past.fracture_count();
      after = stored.sequence;
    }
  }
  // ParaView snapshots: the ones stored before an interruption count (they are replaced as
  // the resumed run passes their times again).
  if (spec.outputs.snapshot_interval.value_or(0.0) > 0.0) {
    if (Result<std::vector<storage::VtkSnapshotRow>> stored =
            store_.vtk_snapshot_index(study_id, job_id);
        stored) {
      point.vtk_snapshots = static_cast<int>(stored->size());
    }
  }
  return point;
}

bool JobService::record_outputs(RunningJob& running, storage::JobRow& job,
                                const JobOutputs& outputs) {
  const std::string& study_id = running.study_id;
  const std::string& job_id = running.job_id;
  // Series samples and PSD snapshots: persisted, then announced. What is already recorded is
  // left out, so a report sent twice is recorded once.
  std::vector<storage::SeriesRow> rows;
  std::vector<int> fracture_counts;
  for (std::size_t i = 0; i < outputs.samples.size(); ++i) {
    if (outputs.samples[i].step <= running.recorded.last_sample_step)
      continue;
    rows.push_back(outputs.samples[i]);
    rows.back().study_id = study_id;
    rows.back().job_id = job_id;
    fracture_counts.push_back(outputs.fracture_counts[i]);
  }
  if (!rows.empty()) {
    if (!persist(running, false, [&] { return store_.append_series(rows); }))
      return false;
    // The batch's events in one append (all or nothing): a sample each, and a fracture count
    // where it changed. One store write per batch rather than per sample is what lets the
    // store keep up with many workers (docs/cluster.md).
    std::vector<Event> events;
    int fracture_count = running.recorded.fracture_count;
    for (std::size_t i = 0; i < rows.size(); ++i) {
      *events.emplace_back().mutable_sample() = sample_message(rows[i]);
      if (fracture_counts[i] != fracture_count) {
        events.emplace_back().set_fracture_count(fracture_counts[i]);
        fracture_count = fracture_counts[i];
      }
    }
    if (!persist(running, false, [&] { return emit_all(study_id, job_id, events); }))
      return false;
    running.recorded.last_sample_step = rows.back().step;
    running.recorded.fracture_count = fracture_count;
    {
      std::lock_guard lock(running.latest_mutex);
      running.latest = sample_message(rows.back());
      running.progress = outputs.progress;
    }
    if (!running.cancel) {  // a cancel has already written CANCELLING; do not undo it
      job.step = outputs.step;
      job.sweep_cap_steps = outputs.sweep_cap_steps;
      job.progress = outputs.progress;
      job.update_time_ms = now_ms();
      if (!persist(running, false, [&] { return store_.update_job(job); }))
        return false;
    }
  }
  if (outputs.vtk_snapshot) {
    storage::VtkSnapshotRow snapshot = *outputs.vtk_snapshot;
    snapshot.study_id = study_id;
    snapshot.job_id = job_id;
    if (!persist(running, false, [&] { return store_.save_vtk_snapshot(snapshot); }))
      return false;
  }
  for (storage::PsdRow psd : outputs.psds) {
    if (psd.index < running.recorded.psds)
      continue;
    psd.study_id = study_id;
    psd.job_id = job_id;
    if (!persist(running, false, [&] { return store_.save_psd(psd); }))
      return false;
    Event event;
    auto* snapshot = event.mutable_psd();
    snapshot->set_trigger(psd.trigger);
    snapshot->set_target(psd.target);
    snapshot->set_plate_height(psd.plate_height);
    snapshot->set_plate_force(psd.plate_force);
    snapshot->set_fragments(static_cast<int>(psd.diameters.size()));
    snapshot->set_step(psd.step);
    if (!persist(running, false, [&] { return emit(study_id, job_id, event); }))
      return false;
    running.recorded.psds = psd.index + 1;
  }
  for (storage::NetworkRow network : outputs.networks) {
    network.study_id = study_id;
    network.job_id = job_id;
    if (!persist(running, false, [&] { return store_.save_network(network); }))
      return false;
  }
  return true;
}

void JobService::succeed(RunningJob& running, storage::JobRow job,
                         std::vector<storage::FragmentRow> fragments) {
  // The fragment table, then the final state.
  if (!persist(running, true, [&] {
        return store_.save_fragments(running.study_id, running.job_id, fragments);
      })) {
    return;
  }
  finish(running, std::move(job), JobState::kSucceeded, "");
}

// A build that never returned (the process died in it: the OOM killer, a crash) is counted
// in the store before building; past kMaxBuildAttempts of them the job is FAILED instead of
// taking a server or worker down again on every start. The count is reset by end_build.
bool JobService::build_allowed(RunningJob& running, const storage::JobRow& job) {
  const std::string label = "studies/" + job.study_id + "/jobs/" + job.id;
  std::int64_t build_attempts = 0;
  if (!persist(running, false, [&]() -> Status {
        Result<std::int64_t> attempts = store_.begin_build(job.study_id, job.id);
        if (!attempts)
          return attempts.error();
        build_attempts = *attempts;
        return Status::Ok();
      })) {
    stop_now(running, job);
    return false;
  }
  if (build_attempts <= kMaxBuildAttempts)
    return true;
  log_->error("job {}: its build never returned {} times; FAILED, not built again", label,
              build_attempts - 1);
  finish(running, job, JobState::kFailed,
         "build: a process died while building this job " + std::to_string(build_attempts - 1) +
             " times (out of memory or a crash); it is not built again");
  return false;
}

void JobService::run_job(const QueuedJob& queued) {
  const std::string key = queued.study_id + "/" + queued.job_id;
  auto running = std::make_shared<RunningJob>();
  running->study_id = queued.study_id;
  running->job_id = queued.job_id;
  running->started = wall_seconds();
  {
    std::lock_guard lock(mutex_);
    running_[key] = running;
  }
  const std::string job_label = "studies/" + queued.study_id + "/jobs/" + queued.job_id;
  std::optional<JobStart> start = begin_job(
      *running, {queued.study_id, queued.job_id, new_lease_id(), options_.lease_holder, false,
                 kLocalLeaseExpiry, 0});
  auto forget = [&] {
    if (start)
      release(start->lease);
    std::lock_guard lock(mutex_);
    running_.erase(key);
  };
  if (!start) {
    forget();
    return;
  }
  storage::JobRow& job = start->job;
  const scene::SceneSpec& spec = start->spec;
  const auto stop_requested = [&running] {
    return running->cancel.load(std::memory_order_relaxed) ||
           running->stop_for_drain.load(std::memory_order_relaxed);
  };
  if (!build_allowed(*running, job)) {
    forget();
    return;
  }
  Result<std::unique_ptr<scene::Simulation>> simulation =
      scene::Simulation::create(spec, stop_requested);
  if (!persist(*running, false,
               [&] { return store_.end_build(queued.study_id, queued.job_id); })) {
    stop_now(*running, job);
    forget();
    return;
  }
  if (!simulation) {
    if (running->cancel) {
      finish(*running, job, JobState::kCancelled, "");
    } else if (!running->stop_for_drain) {  // a drained build stays RUNNING and runs again
      finish(*running, job, JobState::kFailed, simulation.error().message);
    }
    forget();
    return;
  }
  scene::Simulation& sim = **simulation;

  // Resume: restore the checkpoint; the collector leaves out what was recorded before.
  if (Result<std::optional<storage::Checkpoint>> checkpoint =
          store_.load_checkpoint(queued.study_id, queued.job_id);
      checkpoint && checkpoint->has_value()) {
    log_->info("job {} resumes from its checkpoint at step {}", job_label, (*checkpoint)->step);
    if (Status restored = sim.restore((*checkpoint)->bytes); !restored) {
      finish(*running, job, JobState::kFailed, "resume: " + restored.error().message);
      forget();
      return;
    }
  }
  OutputCollector collector(spec, running->recorded);

  const double started = wall_seconds();
  double last_checkpoint = started;
  while (sim.phase() != scene::Phase::kDone) {
    if (running->cancel) {
      finish(*running, job, JobState::kCancelled, "");
      forget();
      return;
    }
    if (running->stop_for_drain) {
      // Best effort: without it the job resumes from its previous checkpoint.
      if (Status saved = store_.save_checkpoint(queued.study_id, queued.job_id,
                                                sim.current().step, sim.checkpoint());
          !saved) {
        log_->warn("job {}: drained without its last checkpoint: {}", job_label,
                   saved.error().message);
      }
      forget();
      return;  // stays RUNNING in the store; resumed on the next start
    }
    if (wall_seconds() - started > options_.job_wall_limit) {
      record_run(job, sim);
      job.stop_reason = kWallTimeLimitStopReason;
      finish(*running, job, JobState::kFailed, wall_limit_error(options_.job_wall_limit));
      forget();
      return;
    }
    Result<scene::Phase> phase = Error::internal("");
    try {
      phase = sim.advance();
    } catch (const std::bad_alloc&) {  // the job fails; the server and its other jobs go on
      phase = Error{ErrorCode::kResourceExhausted, "out of memory while stepping"};
    }
    if (!phase) {
      record_run(job, sim);
      finish(*running, job, JobState::kFailed, phase.error().message);
      forget();
      return;
    }
    if (!record_outputs(*running, job, collector.collect(sim))) {
      stop_now(*running, job);
      forget();
      return;
    }
    if (wall_seconds() - last_checkpoint > options_.checkpoint_interval) {
      const std::vector<std::uint8_t> bytes = sim.checkpoint();
      const std::int64_t step = sim.current().step;
      if (!persist(*running, false, [&] {
            return store_.save_checkpoint(queued.study_id, queued.job_id, step, bytes);
          })) {
        stop_now(*running, job);
        forget();
        return;
      }
      last_checkpoint = wall_seconds();
    }
  }
  record_run(job, sim);
  job.stop_reason = sim.stop_reason();
  job.warnings = scene::run_warnings(spec, sim);
  succeed(*running, job, fragment_rows(sim));
  forget();
}

// --- Workers (`crushd work`) ---

namespace {

Error lease_lost(const std::string& lease_id) {
  return Error{ErrorCode::kFailedPrecondition,
               "lease lost: lease '" + shown(lease_id) +
                   "' is not held (it expired, its job ended or was given back)"};
}

}  // namespace

crush::v1::LeaseJobResponse JobService::lease_message(const RemoteJob& remote) {
  const JobStart& start = remote.start;
  crush::v1::LeaseJobResponse response;
  response.set_lease_id(start.lease.lease_id);
  response.set_job("studies/" + start.job.study_id + "/jobs/" + start.job.id);
  *response.mutable_scene() = start.scene;
  if (Result<std::optional<storage::Checkpoint>> checkpoint =
          store_.load_checkpoint(start.job.study_id, start.job.id);
      checkpoint && checkpoint->has_value()) {
    response.set_checkpoint(std::string((*checkpoint)->bytes.begin(), (*checkpoint)->bytes.end()));
  }
  response.set_lease_seconds(options_.lease_seconds);
  response.set_checkpoint_interval(options_.checkpoint_interval);
  response.set_job_wall_limit(options_.job_wall_limit);
  response.set_last_sample_step(remote.running->recorded.last_sample_step);
  response.set_psds(remote.running->recorded.psds);
  response.set_vtk_snapshots(remote.running->recorded.vtk_snapshots);
  return response;
}

std::shared_ptr<JobService::RemoteJob> JobService::adopt(storage::JobLease wanted,
                                                         const std::string& request_id,
                                                         const std::string& slurm_job) {
  auto running = std::make_shared<RunningJob>();
  running->study_id = wanted.study_id;
  running->job_id = wanted.job_id;
  running->started = wall_seconds();
  const std::string key = wanted.study_id + "/" + wanted.job_id;
  {
    std::lock_guard lock(mutex_);
    running_[key] = running;  // a cancel finds it there
  }
  std::optional<JobStart> start = begin_job(*running, std::move(wanted));
  std::lock_guard lock(mutex_);
  if (!start) {
    running_.erase(key);
    return nullptr;
  }
  auto remote = std::make_shared<RemoteJob>();
  remote->request_id = request_id;
  remote->start = std::move(*start);
  remote->running = running;
  remote_[remote->start.lease.lease_id] = remote;
  if (!request_id.empty())
    lease_requests_[request_id] = remote->start.lease.lease_id;
  if (!slurm_job.empty())
    slurm_jobs_[key] = slurm_job;
  return remote;
}

Result<crush::v1::LeaseJobResponse> JobService::lease_job(
    const crush::v1::LeaseJobRequest& request) {
  if (!options_.remote_workers) {
    return Error{ErrorCode::kFailedPrecondition,
                 "this server runs its jobs itself (crushd serve --executor local); start it "
                 "with --executor workers or slurm to lease jobs to crushd work"};
  }
  if (request.request_id().empty() || request.request_id().size() > 128)
    return Error::invalid_argument("request_id: required, at most 128 characters");
  if (request.worker().empty() || request.worker().size() > 256)
    return Error::invalid_argument("worker: required, at most 256 characters");
  std::string only_study;  // empty: any
  if (!request.study().empty()) {
    Result<std::pair<std::string, std::string>> study = parse_name(request.study());
    if (!study || !study->second.empty())
      return Error::invalid_argument("study: must be studies/{study}, got '" +
                                     shown(request.study()) + "'");
    only_study = study->first;
  }
  if (request.slurm_job().size() > 64 ||
      request.slurm_job().find_first_not_of("0123456789_") != std::string::npos) {
    return Error::invalid_argument("slurm_job: digits and '_' only, at most 64 characters");
  }
  {
    std::lock_guard lock(mutex_);
    if (const auto it = lease_requests_.find(request.request_id()); it != lease_requests_.end()) {
      if (const auto held = remote_.find(it->second); held != remote_.end())
        return lease_message(*held->second);  // a retried LeaseJob
      return Error{ErrorCode::kFailedPrecondition,
                   "request_id: its lease '" + it->second + "' has ended; lease with a new id"};
    }
  }
  while (!draining_) {
    QueuedJob next;
    {
      std::lock_guard lock(mutex_);
      const auto wanted = std::find_if(queue_.begin(), queue_.end(), [&](const QueuedJob& q) {
        return only_study.empty() || q.study_id == only_study;
      });
      if (wanted == queue_.end())
        return crush::v1::LeaseJobResponse();  // nothing queued now
      next = *wanted;
      queue_.erase(wanted);
    }
    const std::int64_t expiry =
        now_ms() + static_cast<std::int64_t>(options_.lease_seconds * 1000.0);
    std::shared_ptr<RemoteJob> remote =
        adopt({next.study_id, next.job_id, new_lease_id(), request.worker(), true, expiry, 0},
              request.request_id(), request.slurm_job());
    if (!remote)
      continue;
    if (!build_allowed(*remote->running, remote->start.job)) {  // its builds killed workers
      forget_remote(*remote);
      continue;
    }
    return lease_message(*remote);
  }
  return crush::v1::LeaseJobResponse();
}

Result<std::shared_ptr<JobService::RemoteJob>> JobService::remote_job(const std::string& lease_id) {
  std::lock_guard lock(mutex_);
  const auto it = remote_.find(lease_id);
  if (it == remote_.end() || it->second->start.lease.expiry_ms < now_ms())
    return lease_lost(lease_id);
  return it->second;
}

void JobService::forget_remote(const RemoteJob& remote) {
  release(remote.start.lease);
  std::lock_guard lock(mutex_);
  remote_.erase(remote.start.lease.lease_id);
  lease_requests_.erase(remote.request_id);
  slurm_jobs_.erase(remote.start.job.study_id + "/" + remote.start.job.id);
  running_.erase(remote.start.job.study_id + "/" + remote.start.job.id);
}

Result<crush::v1::RenewLeaseResponse> JobService::renew_lease(
    const crush::v1::RenewLeaseRequest& request) {
  Result<std::shared_ptr<RemoteJob>> remote = remote_job(request.lease_id());
  if (!remote)
    return remote.error();
  const storage::JobLease& lease = (*remote)->start.lease;
  const std::int64_t now = now_ms();
  const std::int64_t expiry = now + static_cast<std::int64_t>(options_.lease_seconds * 1000.0);
  if (Status renewed = store_.renew_lease(lease.study_id, lease.job_id, lease.lease_id, expiry, now);
      !renewed) {
    return renewed.error();
  }
  {
    std::lock_guard lock(mutex_);
    (*remote)->start.lease.expiry_ms = expiry;
  }
  crush::v1::RenewLeaseResponse response;
  response.set_cancel((*remote)->running->cancel);
  return response;
}

// A worker reports first when its build has returned (built, or stopped cleanly): the build
// attempt counted when the lease was granted (build_allowed) did not kill it.
void JobService::mark_built(RemoteJob& remote) {
  if (remote.built)
    return;
  const storage::JobRow& job = remote.start.job;
  if (Status ended = store_.end_build(job.study_id, job.id); !ended) {
    log_->warn("job studies/{}/jobs/{}: its build count stays: {}", job.study_id, job.id,
               ended.error().message);
    return;  // tried again at the next report
  }
  remote.built = true;
}

// A report of a live lease is applied once per sequence number: a repeated one (a retry after
// a lost reply) is acknowledged without applying it again. `apply` returns false when the job
// stopped meanwhile (drained: the worker reports again to the next server; cancelled: it is
// told to stop).
Result<crush::v1::ReportResponse> JobService::apply_report(
    const std::string& lease_id, std::int64_t sequence,
    const std::function<bool(RemoteJob&)>& apply) {
  Result<std::shared_ptr<RemoteJob>> found = remote_job(lease_id);
  if (!found)
    return found.error();
  RemoteJob& remote = **found;
  std::lock_guard one_at_a_time(remote.report_mutex);
  mark_built(remote);
  if (sequence > remote.applied) {
    if (!apply(remote) && !remote.running->cancel)
      return Error{ErrorCode::kResourceExhausted, "server is shutting down; send it again"};
    remote.applied = sequence;
  }
  crush::v1::ReportResponse response;
  response.set_cancel(remote.running->cancel);
  return response;
}

Result<crush::v1::ReportResponse> JobService::report_progress(
    const crush::v1::ReportProgressRequest& request) {
  return apply_report(request.lease_id(), request.sequence(), [&](RemoteJob& remote) {
    return record_outputs(*remote.running, remote.start.job, outputs_of(request));
  });
}

Result<crush::v1::ReportResponse> JobService::upload_checkpoint(
    const crush::v1::UploadCheckpointRequest& request) {
  return apply_report(request.lease_id(), request.sequence(), [&](RemoteJob& remote) {
    const std::vector<std::uint8_t> bytes(request.checkpoint().begin(), request.checkpoint().end());
    return persist(*remote.running, false, [&] {
      return store_.save_checkpoint(remote.start.job.study_id, remote.start.job.id,
                                    request.step(), bytes);
    });
  });
}

Result<crush::v1::ReportResponse> JobService::report_result(
    const crush::v1::ReportResultRequest& request) {
  {
    std::lock_guard lock(mutex_);
    if (const auto it = ended_leases_.find(request.lease_id());
        it != ended_leases_.end() && it->second == request.sequence()) {
      return crush::v1::ReportResponse();  // a retried result, applied already
    }
  }
  Result<std::shared_ptr<RemoteJob>> found = remote_job(request.lease_id());
  if (!found)
    return found.error();
  RemoteJob& remote = **found;
  std::lock_guard one_at_a_time(remote.report_mutex);
  mark_built(remote);
  storage::JobRow job = remote.start.job;
  job.step = request.step();
  job.sweep_cap_steps = request.sweep_cap_steps();
  switch (request.state()) {
    case crush::v1::SUCCEEDED: {
      job.stop_reason = request.stop_reason();
      job.warnings.assign(request.warnings().begin(), request.warnings().end());
      std::vector<storage::FragmentRow> fragments;
      for (const crush::v1::Fragment& f : request.fragments())
        fragments.push_back(fragment_row_of(f));
      succeed(*remote.running, job, std::move(fragments));
      break;
    }
    case crush::v1::FAILED:
      job.stop_reason = request.stop_reason();
      finish(*remote.running, job, JobState::kFailed,
             request.error().empty() ? "the worker failed without saying why" : request.error());
      break;
    case crush::v1::CANCELLED:
      finish(*remote.running, job, JobState::kCancelled, "");
      break;
    case crush::v1::QUEUED:
      // Given back unfinished (the worker was stopped): run it again, unless it was
      // cancelled (scancel is how a cancel stops a Slurm task's worker).
      if (remote.running->cancel) {
        finish(*remote.running, job, JobState::kCancelled, "");
        break;
      }
      log_->info("job studies/{}/jobs/{} given back by {} at step {}; queued again",
                 job.study_id, job.id, remote.start.lease.holder, request.step());
      forget_remote(remote);
      remember_result(request.lease_id(), request.sequence());
      requeue(job.study_id, job.id);
      return crush::v1::ReportResponse();
    default:
      return Error::invalid_argument(
          "state: must be SUCCEEDED, FAILED, CANCELLED or QUEUED (given back), got " +
          crush::v1::JobState_Name(request.state()));
  }
  forget_remote(remote);
  remember_result(request.lease_id(), request.sequence());
  return crush::v1::ReportResponse();
}

void JobService::remember_result(const std::string& lease_id, std::int64_t sequence) {
  std::lock_guard lock(mutex_);
  ended_leases_[lease_id] = sequence;
  ended_order_.push_back(lease_id);
  if (ended_order_.size() > kRememberedResults) {
    ended_leases_.erase(ended_order_.front());
    ended_order_.pop_front();
  }
}

void JobService::requeue(const std::string& study_id, const std::string& job_id) {
  {
    std::lock_guard lock(mutex_);
    queue_.push_front({study_id, job_id});  // it was first in line once already
  }
  work_available_.notify_all();
}

// Leases whose deadline passed: their workers died, hung or lost the network. Their jobs are
// queued again (a cancelled one is CANCELLED) and resume from their last checkpoint.
void JobService::reap_expired_leases() {
  std::unique_lock lock(mutex_);
  while (!stopping_) {
    work_available_.wait_for(lock, std::chrono::milliseconds(200));
    const std::int64_t now = now_ms();
    std::vector<std::shared_ptr<RemoteJob>> expired;
    for (const auto& [id, remote] : remote_) {
      if (remote->start.lease.expiry_ms < now)
        expired.push_back(remote);
    }
    if (expired.empty())
      continue;
    lock.unlock();
    for (const std::shared_ptr<RemoteJob>& remote : expired) {
      std::lock_guard no_report(remote->report_mutex);
      const storage::JobRow& job = remote->start.job;
      log_->warn("job studies/{}/jobs/{}: the lease of {} expired; {}", job.study_id, job.id,
                 remote->start.lease.holder,
                 remote->running->cancel ? "CANCELLED" : "queued again, to resume");
      forget_remote(*remote);
      if (remote->running->cancel)
        finish(*remote->running, job, JobState::kCancelled, "");
      else
        requeue(job.study_id, job.id);
    }
    lock.lock();
  }
}

void JobService::drain() {
  if (draining_.exchange(true))
    return;
  {
    std::lock_guard lock(mutex_);
    for (auto& [key, running] : running_)
      running->stop_for_drain = true;
  }
  work_available_.notify_all();
  // Every watcher, idle ones too, is told now, so that it ends with "reconnect from sequence
  // k" before the RPC server's shutdown would cancel it ("Cancelling all calls").
  std::lock_guard lock(subscribers_mutex_);
  for (const auto& [id, subscriber] : subscribers_)
    subscriber.second();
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
  Result<crush::v1::Scene> scene = job_scene(*study, *job);
  Result<scene::SceneSpec> spec =
      scene ? scene::from_proto(*scene) : Result<scene::SceneSpec>(scene.error());
  if (spec && !scene::plan(*spec).fragment_table) {
    return Error{ErrorCode::kFailedPrecondition,
                 "studies/" + study_id + "/jobs/" + job_id + " keeps no fragment table: its scene " +
                     (spec->fracture ? "sets outputs.fragment_table to false"
                                     : "has no fracture block")};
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
