#include "jobs/job_service.h"

#include <algorithm>
#include <iomanip>
#include <mutex>
#include <random>
#include <sstream>

#include "crush/scene_io/scene_proto.h"
#include "jobs/job_messages.h"
#include "jobs/job_run.h"
#include "jobs/service_internal.h"

namespace crush::jobs {

using crush::v1::Event;
using storage::JobState;
using namespace detail;

namespace {

std::string new_study_id() {
  return random_hex(12);
}

// A stored scene is sent back whole in every Study: 1 MiB each keeps a Study far below the
// 4 MiB message limit.
constexpr std::size_t kMaxSceneBytes = 1024 * 1024;

}  // namespace

namespace detail {

std::string random_hex(int digits) {
  static std::mutex mutex;
  static std::mt19937_64 generator{std::random_device{}()};
  std::lock_guard lock(mutex);
  std::ostringstream id;
  id << std::hex << std::setw(digits) << std::setfill('0')
     << (generator() & ((std::uint64_t{1} << (4 * digits)) - 1));
  return id.str();
}

std::string shown(const std::string& name) {
  return name.size() <= 64
             ? name
             : name.substr(0, 64) + "... (" + std::to_string(name.size()) + " characters)";
}

}  // namespace detail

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

namespace {

// The seeds of a new study: the request's, or realizations from the scene's seed on.
Result<std::vector<std::uint64_t>> seeds_of(const StudyRequest& request,
                                            const ServiceLimits& limits) {
  std::vector<std::uint64_t> seeds = request.seeds;
  if (seeds.empty()) {
    const int realizations = request.realizations == 0 ? 1 : request.realizations;
    if (realizations < 1 || realizations > limits.max_realizations) {
      return Error::invalid_argument("realizations: must be in [1, " +
                                     std::to_string(limits.max_realizations) + "], got " +
                                     std::to_string(request.realizations));
    }
    for (int r = 0; r < realizations; ++r)
      seeds.push_back(request.scene.seed() + r);
  } else if (static_cast<int>(seeds.size()) > limits.max_realizations) {
    return Error::invalid_argument("seeds: at most " + std::to_string(limits.max_realizations));
  }
  return seeds;
}

Status check_job_count(std::size_t count, const ServiceLimits& limits) {
  if (count > static_cast<std::size_t>(limits.max_jobs_per_study)) {
    return Error::invalid_argument("jobs per study: at most " +
                                   std::to_string(limits.max_jobs_per_study) + ", asked for " +
                                   std::to_string(count));
  }
  return Status::Ok();
}

// One job per (sweep value, seed), numbered in that order.
std::vector<storage::JobRow> job_rows(const storage::StudyRow& study,
                                      const std::vector<std::uint64_t>& seeds) {
  std::vector<storage::JobRow> jobs;
  for (std::size_t v = 0; v < std::max<std::size_t>(1, study.sweep_values.size()); ++v) {
    for (std::uint64_t seed : seeds) {
      storage::JobRow job;
      job.study_id = study.id;
      job.id = std::to_string(jobs.size());
      job.seed = seed;
      job.sweep_value = study.sweep_values.empty() ? 0.0 : study.sweep_values[v];
      job.state = JobState::kQueued;
      job.create_time_ms = job.update_time_ms = study.create_time_ms;
      jobs.push_back(job);
    }
  }
  return jobs;
}

}  // namespace

Result<StudyInfo> JobService::create_study(const StudyRequest& request) {
  if (draining_)
    return Error{ErrorCode::kFailedPrecondition, "server is shutting down"};
  const ServiceLimits& limits = options_.limits;
  // Cheap checks first: the job count needs only the request's sizes, the scene a validation
  // (explicit grains are hulled), and every sweep value a full copy of the scene.
  const std::size_t seed_count = !request.seeds.empty()
                                     ? request.seeds.size()
                                     : static_cast<std::size_t>(std::max(1, request.realizations));
  if (Status s = check_job_count(seed_count * std::max<std::size_t>(1, request.sweep_values.size()),
                                 limits);
      !s) {
    return s.error();
  }
  if (const std::size_t bytes = request.scene.ByteSizeLong(); bytes > kMaxSceneBytes) {
    return Error{ErrorCode::kResourceExhausted, "scene: at most " + std::to_string(kMaxSceneBytes) +
                                                    " bytes, got " + std::to_string(bytes)};
  }
  Result<scene::SceneSpec> spec = scene::from_proto(request.scene);
  if (!spec)
    return Error{spec.error().code, "scene." + spec.error().message};
  if (spec->grains.count > limits.max_grains) {
    return Error{ErrorCode::kResourceExhausted, "scene.grains.count: this server runs at most " +
                                                    std::to_string(limits.max_grains) + " grains"};
  }
  Result<std::vector<std::uint64_t>> seeds = seeds_of(request, limits);
  if (!seeds)
    return seeds.error();
  storage::StudyRow study;
  study.sweep_field = request.sweep_field;
  study.sweep_values = request.sweep_values;
  if (!study.sweep_field.empty() && study.sweep_values.empty())
    return Error::invalid_argument("sweep.values: at least one value for sweep.field");
  Result<StudyScene> scene =
      validated_study_scene(request.scene, study.sweep_field, study.sweep_values);
  if (!scene)
    return scene.error();
  const std::size_t job_count = seeds->size() * std::max<std::size_t>(1, study.sweep_values.size());
  if (Status s = check_job_count(job_count, limits); !s)
    return s.error();
  {
    std::lock_guard lock(mutex_);
    if (static_cast<int>(queue_.size() + job_count) > limits.max_queued_jobs) {
      return Error{ErrorCode::kResourceExhausted,
                   "queue: at most " + std::to_string(limits.max_queued_jobs) + " queued jobs; " +
                       std::to_string(queue_.size()) + " are waiting"};
    }
  }
  Result<std::string> json = stored_scene_json(request.scene);
  if (!json)
    return json.error();
  study.id = new_study_id();
  study.scene_json = std::move(json).value();
  study.request_id = request.request_id;
  study.create_time_ms = study.update_time_ms = now_ms();
  const std::vector<storage::JobRow> jobs = job_rows(study, *seeds);
  Result<storage::StudyRow> created = store_.create_study(study, jobs);
  if (!created)
    return created.error();
  if (created->id == study.id) {  // new (not an idempotent repeat)
    {
      std::lock_guard lock(scenes_mutex_);
      scenes_[study.id] = std::make_shared<const StudyScene>(std::move(scene).value());
    }
    if (Status queued = enqueue_new(study.id, jobs); !queued)
      return queued.error();
    log_->info("study studies/{} created: {} jobs ({} seeds x {} sweep values), scene '{}'",
               study.id, jobs.size(), seeds->size(),
               std::max<std::size_t>(1, study.sweep_values.size()), request.scene.name());
  }
  return study_info(*created);
}

// The QUEUED events first (a job's RUNNING must not precede them), then the queue. The jobs
// are queued even when their events were not stored: they are QUEUED in the store already.
Status JobService::enqueue_new(const std::string& study_id,
                               const std::vector<storage::JobRow>& jobs) {
  Status emitted;
  for (const storage::JobRow& job : jobs) {
    Event event;
    event.set_state(crush::v1::QUEUED);
    if (emitted = emit(study_id, job.id, event); !emitted)
      break;
  }
  {
    std::lock_guard lock(mutex_);
    for (const storage::JobRow& job : jobs)
      queue_.push_back({job.study_id, job.id});
  }
  work_available_.notify_all();
  if (!emitted) {
    return Error{emitted.error().code, "studies/" + study_id +
                                           " is created and queued, but its QUEUED events were "
                                           "not stored: " +
                                           emitted.error().message};
  }
  return Status::Ok();
}

Result<std::shared_ptr<const StudyScene>> JobService::study_scene(const storage::StudyRow& row) {
  {
    std::lock_guard lock(scenes_mutex_);
    if (const auto it = scenes_.find(row.id); it != scenes_.end())
      return it->second;
  }
  Result<StudyScene> parsed = stored_study_scene(row);
  if (!parsed)
    return parsed.error();
  auto scene = std::make_shared<const StudyScene>(std::move(parsed).value());
  std::lock_guard lock(scenes_mutex_);
  return scenes_.try_emplace(row.id, std::move(scene)).first->second;
}

Result<StudyInfo> JobService::cancel_study(const std::string& name) {
  Result<StudyInfo> study = get_study(name);
  if (!study)
    return study.error();
  const std::string study_id = parse_name(name)->first;
  if (is_final(study->state)) {
    return Error{ErrorCode::kFailedPrecondition,
                 name + " is already finished (" + state_name(study->state) + ")"};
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
    Event event;  // the event first, then the row (see finish)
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
  Result<StudyInfo> study = get_study(name);
  if (!study)
    return study.error();
  if (!is_final(study->state)) {
    return Error{ErrorCode::kFailedPrecondition, name + " is not finished; cancel it first"};
  }
  const std::string study_id = parse_name(name)->first;
  if (Status deleted = store_.delete_study(study_id); !deleted)
    return deleted;
  std::lock_guard lock(scenes_mutex_);
  scenes_.erase(study_id);
  return Status::Ok();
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
    JobRun(*this, job.study_id, job.job_id).run();
  }
}

void JobService::requeue(const std::string& study_id, const std::string& job_id) {
  {
    std::lock_guard lock(mutex_);
    queue_.push_front({study_id, job_id});  // it was first in line once already
  }
  work_available_.notify_all();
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

}  // namespace crush::jobs
