#include "jobs/job_run.h"

#include <algorithm>
#include <limits>
#include <new>

#include "crush/scene/run_report.h"
#include "crush/scene_io/scene_proto.h"
#include "jobs/job_messages.h"
#include "jobs/service_internal.h"

namespace crush::jobs {

using crush::v1::Event;
using storage::JobState;
using namespace detail;

namespace {

// What the job's row says of the run so far: its step and the steps that ended at the sweep cap.
void record_run(storage::JobRow& job, const scene::Simulation& sim) {
  job.step = sim.current().step;
  job.sweep_cap_steps = sim.sweep_cap_steps();
}

// The deadline of an in-process worker's lease: none (see job_service.h, "Leases").
constexpr std::int64_t kLocalLeaseExpiry = std::numeric_limits<std::int64_t>::max();

// Builds of one job that may start and never return (the process died in them) before the
// job is FAILED instead of built again (docs/reliability.md).
constexpr std::int64_t kMaxBuildAttempts = 3;

}  // namespace

void JobService::finish(RunningJob& running, storage::JobRow job, JobState state,
                        const std::string& error) {
  // The final events are persisted before the job row says it is final: a watcher ends its
  // stream once the job is final and it has sent every event, so the order matters.
  // Final writes wait out a store fault (see persist); only a drain gives up on them, and
  // then the job resumes on the next start.
  const std::string label = job_label(running.study_id, running.job_id);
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
    log_->info("job {} {} after {:.1f} s at step {}{}", label, state_name(state), seconds, job.step,
               job.stop_reason.empty() ? "" : ", stop reason " + job.stop_reason);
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

std::optional<JobService::StartRows> JobService::start_rows(RunningJob& running) {
  std::optional<StartRows> rows;
  if (!persist(running, false, [&]() -> Status {
        Result<storage::JobRow> job = store_.get_job(running.study_id, running.job_id);
        Result<storage::StudyRow> study = store_.get_study(running.study_id);
        if (job && study) {
          rows = StartRows{std::move(job).value(), std::move(study).value()};
          return Status::Ok();
        }
        const Error& error = job ? study.error() : job.error();
        return error.code == ErrorCode::kNotFound ? Status::Ok() : Status(error);  // deleted
      })) {
    return std::nullopt;
  }
  return rows;
}

// The job's scene and its spec, from the study's scene (parsed once, study_scene.h).
Status JobService::resolve_scene(JobStart& start, const storage::StudyRow& study) {
  Result<std::shared_ptr<const StudyScene>> parsed = study_scene(study);
  if (!parsed)
    return parsed.error();
  Result<crush::v1::Scene> scene = job_scene(**parsed, start.job);
  if (!scene)
    return scene.error();
  start.scene = std::move(scene).value();
  Result<scene::SceneSpec> spec = scene::from_proto(start.scene);
  if (!spec)
    return spec.error();
  start.spec = std::move(spec).value();
  return Status::Ok();
}

std::optional<JobService::JobStart> JobService::begin_job(RunningJob& running,
                                                          storage::JobLease wanted) {
  const std::string label = job_label(running.study_id, running.job_id);
  const std::optional<StartRows> rows = start_rows(running);
  if (!rows)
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
  JobStart start{*claimed, rows->job, {}, {}};
  storage::JobRow& job = start.job;
  if (job.state == JobState::kCancelling || job.state == JobState::kCancelled) {
    if (job.state == JobState::kCancelling)
      finish(running, job, JobState::kCancelled, "");
    release(start.lease);
    return std::nullopt;
  }
  if (Status resolved = resolve_scene(start, rows->study); !resolved) {
    finish(running, job, JobState::kFailed, resolved.error().message);
    release(start.lease);
    return std::nullopt;
  }
  // RUNNING before the grains are built: building takes seconds for a large scene, and a
  // cancel or a drain must reach it there (checked between grains).
  if (job.state != JobState::kRunning) {
    log_->info("job {} RUNNING after {:.1f} s queued (seed {}{}){}", label,
               static_cast<double>(now_ms() - job.create_time_ms) / 1000.0, job.seed,
               rows->study.sweep_field.empty()
                   ? std::string()
                   : ", " + rows->study.sweep_field + " = " + std::to_string(job.sweep_value),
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
  Result<ResumePoint> recorded = resume_point(running.study_id, running.job_id, start.spec);
  if (!recorded) {
    finish(running, job, JobState::kFailed, "resume: " + recorded.error().message);
    release(start.lease);
    return std::nullopt;
  }
  running.recorded = *recorded;
  return start;
}

// A lease that cannot be given back is only logged: the job's state is already stored, and
// the lease ends at its deadline, or (an in-process worker's) at the next start.
void JobService::release(const storage::JobLease& lease) {
  if (Status released = store_.release_lease(lease.study_id, lease.job_id, lease.lease_id);
      !released) {
    log_->warn("job studies/{}/jobs/{}: its lease stays until it expires or the next start: {}",
               lease.study_id, lease.job_id, released.error().message);
  }
}

// What was recorded is what the job's events say (a series row may have been written without
// its event when the server died in between; the row is rewritten on the way).
Result<ResumePoint> JobService::resume_point(const std::string& study_id, const std::string& job_id,
                                             const scene::SceneSpec& spec) {
  ResumePoint point;
  for (std::int64_t after = 0;;) {
    Result<std::vector<storage::EventRow>> page =
        store_.job_events_after(study_id, job_id, after, 10000);
    if (!page)
      return Error{page.error().code, "its events cannot be read: " + page.error().message};
    if (page->empty())
      break;
    for (const storage::EventRow& stored : *page) {
      Event past;
      if (!past.ParseFromString(stored.payload)) {
        return Error::internal("its stored event " + std::to_string(stored.sequence) +
                               " is corrupt");
      }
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
    Result<std::vector<storage::VtkSnapshotRow>> stored =
        store_.vtk_snapshot_index(study_id, job_id);
    if (!stored) {
      return Error{stored.error().code,
                   "its ParaView snapshots cannot be read: " + stored.error().message};
    }
    point.vtk_snapshots = static_cast<int>(stored->size());
  }
  return point;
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
  const std::string label = job_label(job.study_id, job.id);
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

JobRun::JobRun(JobService& service, const std::string& study_id, const std::string& job_id)
    : service_(service),
      key_(study_id + "/" + job_id),
      label_(job_label(study_id, job_id)),
      running_(std::make_shared<JobService::RunningJob>()) {
  running_->study_id = study_id;
  running_->job_id = job_id;
  running_->started = wall_seconds();
  std::lock_guard lock(service_.mutex_);
  service_.running_[key_] = running_;
}

JobRun::~JobRun() {
  if (start_)
    service_.release(start_->lease);
  std::lock_guard lock(service_.mutex_);
  service_.running_.erase(key_);
}

void JobRun::run() {
  if (!begin())
    return;
  std::unique_ptr<scene::Simulation> sim = build();
  if (!sim || !resume(*sim))
    return;
  OutputCollector collector(start_->spec, running_->recorded);
  started_ = last_checkpoint_ = wall_seconds();
  while (sim->phase() != scene::Phase::kDone) {
    if (!step(*sim, collector) || !checkpoint(*sim))
      return;
  }
  succeed(*sim);
}

bool JobRun::begin() {
  start_ =
      service_.begin_job(*running_, {running_->study_id, running_->job_id, new_lease_id(),
                                     service_.options_.lease_holder, false, kLocalLeaseExpiry, 0});
  return start_.has_value();
}

std::unique_ptr<scene::Simulation> JobRun::build() {
  JobService::RunningJob& running = *running_;
  storage::JobRow& job = start_->job;
  if (!service_.build_allowed(running, job))
    return nullptr;
  const auto stop_requested = [&running] {
    return running.cancel.load(std::memory_order_relaxed) ||
           running.stop_for_drain.load(std::memory_order_relaxed);
  };
  Result<std::unique_ptr<scene::Simulation>> simulation =
      scene::Simulation::create(start_->spec, stop_requested);
  if (!service_.persist(running, false, [&] {
        return service_.store_.end_build(running.study_id, running.job_id);
      })) {
    service_.stop_now(running, job);
    return nullptr;
  }
  if (!simulation) {
    if (running.cancel) {
      service_.finish(running, job, JobState::kCancelled, "");
    } else if (!running.stop_for_drain) {  // a drained build stays RUNNING and runs again
      service_.finish(running, job, JobState::kFailed, simulation.error().message);
    }
    return nullptr;
  }
  return std::move(simulation).value();
}

// The collector leaves out what was recorded before (running.recorded, set by begin_job).
bool JobRun::resume(scene::Simulation& sim) {
  Result<std::optional<storage::Checkpoint>> checkpoint =
      service_.store_.load_checkpoint(running_->study_id, running_->job_id);
  if (!checkpoint) {
    service_.finish(*running_, start_->job, JobState::kFailed,
                    "resume: its checkpoint cannot be read: " + checkpoint.error().message);
    return false;
  }
  if (!checkpoint->has_value())
    return true;
  service_.log_->info("job {} resumes from its checkpoint at step {}", label_, (*checkpoint)->step);
  if (Status restored = sim.restore((*checkpoint)->bytes); !restored) {
    service_.finish(*running_, start_->job, JobState::kFailed,
                    "resume: " + restored.error().message);
    return false;
  }
  return true;
}

bool JobRun::step(scene::Simulation& sim, OutputCollector& collector) {
  JobService::RunningJob& running = *running_;
  storage::JobRow& job = start_->job;
  if (running.stop_for_drain && !running.cancel) {  // a cancel wins over a drain
    // Best effort: without it the job resumes from its previous checkpoint, which is stored.
    if (Status saved = service_.store_.save_checkpoint(running.study_id, running.job_id,
                                                       sim.current().step, sim.checkpoint());
        !saved) {
      service_.log_->warn("job {}: drained without its last checkpoint: {}", label_,
                          saved.error().message);
    }
    return false;  // stays RUNNING in the store; resumed on the next start
  }
  Result<scene::Phase> phase = Error::internal("");
  try {
    phase = sim.advance();
  } catch (const std::bad_alloc&) {  // the job fails; the server and its other jobs go on
    phase = Error{ErrorCode::kResourceExhausted, "out of memory while stepping"};
  }
  if (!phase) {
    fail(sim, job.stop_reason, phase.error().message);
    return false;
  }
  // A run the service ends (cancelled, or past --job-wall-limit) ends after this step, its
  // series with a sample of it carrying why (a sample of its own if the step took one).
  const std::optional<std::string> ended = ended_from_outside();
  if (!service_.publish(running, job,
                        ended ? collector.last_sample(sim, *ended) : collector.collect(sim))) {
    service_.stop_now(running, job);
    return false;
  }
  if (!ended)
    return true;
  if (*ended == kWallTimeLimitStopReason) {
    fail(sim, kWallTimeLimitStopReason, wall_limit_error(service_.options_.job_wall_limit));
  } else {
    storage::JobRow cancelled = job;
    record_run(cancelled, sim);  // its step and steps at the sweep cap, as its last sample's
    service_.finish(running, std::move(cancelled), JobState::kCancelled, "");
  }
  return false;
}

std::optional<std::string> JobRun::ended_from_outside() const {
  if (running_->cancel)
    return std::string(kCancelledStopReason);
  if (wall_seconds() - started_ > service_.options_.job_wall_limit)
    return std::string(kWallTimeLimitStopReason);
  return std::nullopt;
}

bool JobRun::checkpoint(scene::Simulation& sim) {
  if (wall_seconds() - last_checkpoint_ <= service_.options_.checkpoint_interval)
    return true;
  const std::vector<std::uint8_t> bytes = sim.checkpoint();
  const std::int64_t step = sim.current().step;
  if (!service_.persist(*running_, false, [&] {
        return service_.store_.save_checkpoint(running_->study_id, running_->job_id, step, bytes);
      })) {
    service_.stop_now(*running_, start_->job);
    return false;
  }
  last_checkpoint_ = wall_seconds();
  return true;
}

void JobRun::succeed(const scene::Simulation& sim) {
  storage::JobRow job = start_->job;
  record_run(job, sim);
  job.stop_reason = sim.stop_reason();
  job.warnings = scene::run_warnings(start_->spec, sim);
  service_.succeed(*running_, std::move(job), fragment_rows(sim));
}

void JobRun::fail(const scene::Simulation& sim, const std::string& stop_reason,
                  const std::string& error) {
  storage::JobRow job = start_->job;
  record_run(job, sim);
  job.stop_reason = stop_reason;
  service_.finish(*running_, std::move(job), JobState::kFailed, error);
}

}  // namespace crush::jobs
