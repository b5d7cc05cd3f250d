// Jobs leased to `crushd work` processes (proto/crush/v1/worker_service.proto): the lease, its
// renewals, the worker's reports, and the leases that expire.
#include <algorithm>

#include "jobs/job_service.h"
#include "jobs/service_internal.h"

namespace crush::jobs {

using storage::JobState;
using namespace detail;

namespace {

Error lease_lost(const std::string& lease_id) {
  return Error{ErrorCode::kFailedPrecondition,
               "lease lost: lease '" + shown(lease_id) +
                   "' is not held (it expired, its job ended or was given back)"};
}

Result<std::optional<LeaseGrant>> granted(Result<LeaseGrant> grant) {
  if (!grant)
    return grant.error();
  return std::optional<LeaseGrant>(std::move(*grant));
}

}  // namespace

Result<LeaseGrant> JobService::lease_grant(const RemoteJob& remote) {
  const JobStart& start = remote.start;
  LeaseGrant grant;
  grant.lease_id = start.lease.lease_id;
  grant.job = job_label(start.job.study_id, start.job.id);
  grant.scene = start.scene;
  Result<std::optional<storage::Checkpoint>> checkpoint =
      store_.load_checkpoint(start.job.study_id, start.job.id);
  if (!checkpoint) {
    return Error{checkpoint.error().code,
                 job_label(start.job.study_id, start.job.id) +
                     ": its checkpoint cannot be read: " + checkpoint.error().message};
  }
  if (checkpoint->has_value())
    grant.checkpoint = std::move((*checkpoint)->bytes);
  grant.lease_seconds = options_.lease_seconds;
  grant.checkpoint_interval = options_.checkpoint_interval;
  grant.job_wall_limit = options_.job_wall_limit;
  grant.last_sample_step = remote.running->recorded.last_sample_step;
  grant.psds = remote.running->recorded.psds;
  grant.vtk_snapshots = remote.running->recorded.vtk_snapshots;
  return grant;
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

Result<std::optional<LeaseGrant>> JobService::lease_job(const LeaseRequest& request) {
  if (!options_.remote_workers) {
    return Error{ErrorCode::kFailedPrecondition,
                 "this server runs its jobs itself (crushd serve --executor local); start it "
                 "with --executor workers or slurm to lease jobs to crushd work"};
  }
  if (request.request_id.empty() || request.request_id.size() > 128)
    return Error::invalid_argument("request_id: required, at most 128 characters");
  if (request.worker.empty() || request.worker.size() > 256)
    return Error::invalid_argument("worker: required, at most 256 characters");
  std::string only_study;  // empty: any
  if (!request.study.empty()) {
    Result<std::pair<std::string, std::string>> study = parse_name(request.study);
    if (!study || !study->second.empty())
      return Error::invalid_argument("study: must be studies/{study}, got '" +
                                     shown(request.study) + "'");
    only_study = study->first;
  }
  if (request.slurm_job.size() > 64 ||
      request.slurm_job.find_first_not_of("0123456789_") != std::string::npos) {
    return Error::invalid_argument("slurm_job: digits and '_' only, at most 64 characters");
  }
  {
    std::lock_guard lock(mutex_);
    if (const auto it = lease_requests_.find(request.request_id); it != lease_requests_.end()) {
      if (const auto held = remote_.find(it->second); held != remote_.end())
        return granted(lease_grant(*held->second));  // a retried LeaseJob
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
        return std::optional<LeaseGrant>();  // nothing queued now
      next = *wanted;
      queue_.erase(wanted);
    }
    const std::int64_t expiry =
        now_ms() + static_cast<std::int64_t>(options_.lease_seconds * 1000.0);
    std::shared_ptr<RemoteJob> remote =
        adopt({next.study_id, next.job_id, new_lease_id(), request.worker, true, expiry, 0},
              request.request_id, request.slurm_job);
    if (!remote)
      continue;
    if (!build_allowed(*remote->running, remote->start.job)) {  // its builds killed workers
      forget_remote(*remote);
      continue;
    }
    Result<LeaseGrant> grant = lease_grant(*remote);
    if (!grant) {  // given back unbuilt: the call fails, the job is queued again
      mark_built(*remote);
      forget_remote(*remote);
      requeue(next.study_id, next.job_id);
    }
    return granted(std::move(grant));
  }
  return std::optional<LeaseGrant>();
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

Result<JobService::WorkerAnswer> JobService::renew_lease(const std::string& lease_id) {
  Result<std::shared_ptr<RemoteJob>> remote = remote_job(lease_id);
  if (!remote)
    return remote.error();
  const storage::JobLease& lease = (*remote)->start.lease;
  const std::int64_t now = now_ms();
  const std::int64_t expiry = now + static_cast<std::int64_t>(options_.lease_seconds * 1000.0);
  if (Status renewed =
          store_.renew_lease(lease.study_id, lease.job_id, lease.lease_id, expiry, now);
      !renewed) {
    return renewed.error();
  }
  {
    std::lock_guard lock(mutex_);
    (*remote)->start.lease.expiry_ms = expiry;
  }
  return WorkerAnswer{(*remote)->running->cancel};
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

// Any report of a live lease: one at a time per job, the first saying that its build returned.
Result<JobService::WorkerAnswer> JobService::on_report(
    const std::string& lease_id, const std::function<Result<WorkerAnswer>(RemoteJob&)>& handle) {
  Result<std::shared_ptr<RemoteJob>> found = remote_job(lease_id);
  if (!found)
    return found.error();
  RemoteJob& remote = **found;
  std::lock_guard one_at_a_time(remote.report_mutex);
  mark_built(remote);
  return handle(remote);
}

// A report of a live lease is applied once per sequence number: a repeated one (a retry after
// a lost reply) is acknowledged without applying it again. `apply` returns false when the job
// stopped meanwhile (drained: the worker reports again to the next server; cancelled: it is
// told to stop).
Result<JobService::WorkerAnswer> JobService::apply_report(
    const std::string& lease_id, std::int64_t sequence,
    const std::function<bool(RemoteJob&)>& apply) {
  return on_report(lease_id, [&](RemoteJob& remote) -> Result<WorkerAnswer> {
    if (sequence > remote.applied) {
      if (!apply(remote) && !remote.running->cancel)
        return Error{ErrorCode::kResourceExhausted, "server is shutting down; send it again"};
      remote.applied = sequence;
    }
    return WorkerAnswer{remote.running->cancel};
  });
}

Result<JobService::WorkerAnswer> JobService::report_progress(const std::string& lease_id,
                                                             std::int64_t sequence,
                                                             const JobOutputs& outputs) {
  return apply_report(lease_id, sequence, [&](RemoteJob& remote) {
    return publish(*remote.running, remote.start.job, outputs);
  });
}

Result<JobService::WorkerAnswer> JobService::upload_checkpoint(const std::string& lease_id,
                                                               std::int64_t sequence,
                                                               std::int64_t step,
                                                               std::vector<std::uint8_t> bytes) {
  return apply_report(lease_id, sequence, [&](RemoteJob& remote) {
    return persist(*remote.running, false, [&] {
      return store_.save_checkpoint(remote.start.job.study_id, remote.start.job.id, step, bytes);
    });
  });
}

Result<JobService::WorkerAnswer> JobService::report_result(const std::string& lease_id,
                                                           std::int64_t sequence,
                                                           const WorkerResult& result) {
  {
    std::lock_guard lock(mutex_);
    if (const auto it = ended_leases_.find(lease_id);
        it != ended_leases_.end() && it->second == sequence) {
      return WorkerAnswer{};  // a retried result, applied already
    }
  }
  return on_report(
      lease_id, [&](RemoteJob& remote) { return end_remote(remote, lease_id, sequence, result); });
}

Result<JobService::WorkerAnswer> JobService::end_remote(RemoteJob& remote,
                                                        const std::string& lease_id,
                                                        std::int64_t sequence,
                                                        const WorkerResult& result) {
  storage::JobRow job = remote.start.job;
  job.step = result.step;
  job.sweep_cap_steps = result.sweep_cap_steps;
  switch (result.state) {
    case JobState::kSucceeded:
      job.stop_reason = result.stop_reason;
      job.warnings = result.warnings;
      succeed(*remote.running, job, result.fragments);
      break;
    case JobState::kFailed:
      job.stop_reason = result.stop_reason;
      finish(*remote.running, job, JobState::kFailed,
             result.error.empty() ? "the worker failed without saying why" : result.error);
      break;
    case JobState::kCancelled:
      finish(*remote.running, job, JobState::kCancelled, "");
      break;
    case JobState::kQueued:
      // Given back unfinished (the worker was stopped): run it again, unless it was
      // cancelled (scancel is how a cancel stops a Slurm task's worker).
      if (remote.running->cancel) {
        finish(*remote.running, job, JobState::kCancelled, "");
        break;
      }
      log_->info("job studies/{}/jobs/{} given back by {} at step {}; queued again", job.study_id,
                 job.id, remote.start.lease.holder, result.step);
      forget_remote(remote);
      remember_result(lease_id, sequence);
      requeue(job.study_id, job.id);
      return WorkerAnswer{};
    case JobState::kRunning:
    case JobState::kCancelling:
      return Error::invalid_argument(
          "state: must be SUCCEEDED, FAILED, CANCELLED or QUEUED (given back), got " +
          std::to_string(static_cast<int>(result.state)));
  }
  forget_remote(remote);
  remember_result(lease_id, sequence);
  return WorkerAnswer{};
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

}  // namespace crush::jobs
