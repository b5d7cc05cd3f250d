#include "worker/worker.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <iomanip>
#include <mutex>
#include <new>
#include <random>
#include <sstream>
#include <thread>

#include "crush/scene/run_report.h"
#include "crush/scene_io/scene_proto.h"
#include "crush/scene/simulation.h"
#include "jobs/job_messages.h"
#include "jobs/job_outputs.h"

namespace crush::worker {
namespace {

using crush::v1::JobState;

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// 32 random hex digits: a LeaseJob request id, unique per lease asked for.
std::string new_request_id() {
  static std::mutex mutex;
  static std::mt19937_64 generator{std::random_device{}()};
  std::lock_guard lock(mutex);
  std::ostringstream id;
  id << std::hex << std::setfill('0') << std::setw(16) << generator() << std::setw(16)
     << generator();
  return id.str();
}

// Adds a later batch to the pending one: rows appended, the run's state from the later one.
void append(jobs::JobOutputs& pending, jobs::JobOutputs batch) {
  auto move_into = [](auto& to, auto& from) {
    to.insert(to.end(), std::make_move_iterator(from.begin()), std::make_move_iterator(from.end()));
  };
  move_into(pending.samples, batch.samples);
  move_into(pending.fracture_counts, batch.fracture_counts);
  move_into(pending.psds, batch.psds);
  move_into(pending.networks, batch.networks);
  if (batch.vtk_snapshot)
    pending.vtk_snapshot = std::move(batch.vtk_snapshot);
  pending.step = batch.step;
  pending.sweep_cap_steps = batch.sweep_cap_steps;
  pending.progress = batch.progress;
}

bool holds_rows(const jobs::JobOutputs& o) {
  return !o.samples.empty() || !o.psds.empty() || !o.networks.empty() || o.vtk_snapshot;
}

// One leased job, from its build to its ReportResult (stages 2-5 of worker.h).
class JobRun {
 public:
  enum class End { kSucceeded, kFailed, kCancelled, kGivenBack, kLost };

  JobRun(WorkerChannel& channel, const crush::v1::LeaseJobResponse& lease,
         const std::atomic<bool>& stop, const WorkerOptions& options, spdlog::logger& log)
      : channel_(channel), lease_(lease), stop_(stop), options_(options), log_(log) {
    heartbeat_ = std::thread([this] { renew_until_done(); });
  }
  ~JobRun() {
    {
      std::lock_guard lock(heartbeat_mutex_);
      done_ = true;
    }
    heartbeat_wake_.notify_all();
    heartbeat_.join();
  }
  JobRun(const JobRun&) = delete;
  JobRun& operator=(const JobRun&) = delete;

  End run() {
    Result<scene::SceneSpec> spec = scene::from_proto(lease_.scene());
    if (!spec)
      return end(JobState::FAILED, spec.error().message, nullptr);
    const auto stop_requested = [this] { return cancel_ || lost_ || stop_; };
    Result<std::unique_ptr<scene::Simulation>> built =
        scene::Simulation::create(*spec, stop_requested);
    if (!built) {
      if (lost_)
        return End::kLost;
      if (stop_)
        return give_back(nullptr);
      if (cancel_)
        return end(JobState::CANCELLED, "", nullptr);
      return end(JobState::FAILED, built.error().message, nullptr);
    }
    scene::Simulation& sim = **built;
    if (!report(jobs::JobOutputs{}))  // the build returned (worker.h, stage 2)
      return End::kLost;
    if (!lease_.checkpoint().empty()) {
      const std::vector<std::uint8_t> bytes(lease_.checkpoint().begin(), lease_.checkpoint().end());
      if (Status restored = sim.restore(bytes); !restored)
        return end(JobState::FAILED, "resume: " + restored.error().message, nullptr);
      log_.info("job {} resumes from its checkpoint at step {}", lease_.job(), sim.current().step);
    }
    jobs::ResumePoint recorded;
    recorded.last_sample_step = lease_.last_sample_step();
    recorded.psds = lease_.psds();
    recorded.vtk_snapshots = lease_.vtk_snapshots();
    jobs::OutputCollector collector(*spec, recorded);

    const double started = wall_seconds();
    double last_report = started;
    double last_checkpoint = started;
    while (sim.phase() != scene::Phase::kDone) {
      if (lost_)
        return End::kLost;
      if (stop_ && !cancel_)
        return give_back(&sim);
      Result<scene::Phase> phase = Error::internal("");
      try {
        phase = sim.advance();
      } catch (const std::bad_alloc&) {  // the job fails; the worker goes on with the next
        phase = Error{ErrorCode::kResourceExhausted, "out of memory while stepping"};
      }
      if (!phase)
        return end(JobState::FAILED, phase.error().message, &sim);
      // A run the service ends (cancelled, or past --job-wall-limit) ends after this step, its
      // series with a sample of it carrying why, as an in-process run's does (job_run.cpp).
      const bool past_limit = wall_seconds() - started > lease_.job_wall_limit();
      const char* ended = cancel_      ? jobs::kCancelledStopReason
                          : past_limit ? jobs::kWallTimeLimitStopReason
                                       : nullptr;
      append(pending_, ended ? collector.last_sample(sim, ended) : collector.collect(sim));
      if (cancel_)
        return end(JobState::CANCELLED, "", &sim);
      if (past_limit) {
        stop_reason_ = jobs::kWallTimeLimitStopReason;
        return end(JobState::FAILED, jobs::wall_limit_error(lease_.job_wall_limit()), &sim);
      }
      const double now = wall_seconds();
      const bool snapshot = !pending_.psds.empty() || pending_.vtk_snapshot.has_value();
      if (snapshot || now - last_report > options_.report_interval) {
        if (!flush())
          return End::kLost;
        last_report = now;
      }
      if (now - last_checkpoint > lease_.checkpoint_interval()) {
        if (!upload_checkpoint(sim))
          return End::kLost;
        last_checkpoint = wall_seconds();
      }
    }
    stop_reason_ = sim.stop_reason();
    warnings_ = scene::run_warnings(*spec, sim);
    return end(JobState::SUCCEEDED, "", &sim);
  }

 private:
  // The lease's heartbeat: every lease_seconds / 3 until the job ends.
  void renew_until_done() {
    const auto period = std::chrono::duration<double>(std::max(lease_.lease_seconds() / 3.0, 0.05));
    std::unique_lock lock(heartbeat_mutex_);
    while (!heartbeat_wake_.wait_for(lock, period, [this] { return done_; })) {
      lock.unlock();
      crush::v1::RenewLeaseRequest request;
      request.set_lease_id(lease_.lease_id());
      Result<crush::v1::RenewLeaseResponse> renewed = channel_.renew_lease(request);
      if (renewed && renewed->cancel()) {
        cancel_ = true;
      } else if (!renewed && renewed.error().code == ErrorCode::kFailedPrecondition) {
        log_.warn("job {}: {}", lease_.job(), renewed.error().message);
        lost_ = true;
      } else if (!renewed) {  // crushd unreachable: the next beat may still be in time
        log_.warn("job {}: the lease was not renewed: {}", lease_.job(), renewed.error().message);
      }
      lock.lock();
    }
  }

  // What a report's answer means for the job: go on, stop (cancelled) or drop it (lost).
  bool answered(const Result<crush::v1::ReportResponse>& response, const char* what) {
    if (!response) {
      log_.warn("job {}: {} not delivered, the job is dropped here: {}", lease_.job(), what,
                response.error().message);
      lost_ = true;
      return false;
    }
    if (response->cancel())
      cancel_ = true;
    return true;
  }

  bool report(const jobs::JobOutputs& outputs) {
    crush::v1::ReportProgressRequest request = jobs::progress_report(outputs);
    request.set_lease_id(lease_.lease_id());
    request.set_sequence(next_sequence_++);
    return answered(channel_.report_progress(request), "a progress report");
  }

  // Sends what is pending (nothing to send: no call).
  bool flush() {
    if (!holds_rows(pending_))
      return true;
    const bool sent = report(pending_);
    pending_ = jobs::JobOutputs{};
    return sent;
  }

  // A checkpoint follows the report of every row before it, so a resume from it misses none.
  bool upload_checkpoint(const scene::Simulation& sim) {
    if (!flush())
      return false;
    const std::vector<std::uint8_t> bytes = sim.checkpoint();
    crush::v1::UploadCheckpointRequest request;
    request.set_lease_id(lease_.lease_id());
    request.set_sequence(next_sequence_++);
    request.set_step(sim.current().step);
    request.set_checkpoint(std::string(bytes.begin(), bytes.end()));
    return answered(channel_.upload_checkpoint(request), "a checkpoint");
  }

  // Stopped (SIGTERM): a last checkpoint, then the job goes back to the queue.
  End give_back(const scene::Simulation* sim) {
    if (sim && !upload_checkpoint(*sim))
      return End::kLost;
    log_.info("job {} given back at step {}", lease_.job(), sim ? sim->current().step : 0);
    return end(JobState::QUEUED, "", sim);
  }

  End end(JobState state, const std::string& error, const scene::Simulation* sim) {
    if (!flush())
      return End::kLost;
    crush::v1::ReportResultRequest request;
    request.set_lease_id(lease_.lease_id());
    request.set_sequence(next_sequence_++);
    request.set_state(state);
    request.set_error(error);
    request.set_stop_reason(stop_reason_);
    for (const std::string& warning : warnings_)
      request.add_warnings(warning);
    if (sim) {
      request.set_step(sim->current().step);
      request.set_sweep_cap_steps(sim->sweep_cap_steps());
      if (state == JobState::SUCCEEDED) {
        for (const storage::FragmentRow& row : jobs::fragment_rows(*sim))
          *request.add_fragments() = jobs::fragment_message(row);
      }
    }
    if (!answered(channel_.report_result(request), "the result"))
      return End::kLost;
    switch (state) {
      case JobState::SUCCEEDED:
        return End::kSucceeded;
      case JobState::CANCELLED:
        return End::kCancelled;
      case JobState::QUEUED:
        return End::kGivenBack;
      default:
        log_.warn("job {} FAILED: {}", lease_.job(), error);
        return End::kFailed;
    }
  }

  WorkerChannel& channel_;
  const crush::v1::LeaseJobResponse& lease_;
  const std::atomic<bool>& stop_;
  const WorkerOptions& options_;
  spdlog::logger& log_;
  std::atomic<bool> cancel_{false};  // crushd said the study was cancelled
  std::atomic<bool> lost_{false};    // the lease is no longer this worker's
  std::int64_t next_sequence_ = 1;   // of the lease's reports (worker_service.proto)
  jobs::JobOutputs pending_;         // collected, not yet reported
  std::string stop_reason_;
  std::vector<std::string> warnings_;
  std::thread heartbeat_;
  std::mutex heartbeat_mutex_;
  std::condition_variable heartbeat_wake_;
  bool done_ = false;  // guarded by heartbeat_mutex_
};

}  // namespace

Result<WorkerSummary> run_worker(WorkerChannel& channel, const WorkerOptions& options,
                                 const std::atomic<bool>& stop) {
  const std::shared_ptr<spdlog::logger> log =
      options.logger ? options.logger : spdlog::default_logger();
  WorkerSummary summary;
  int ended = 0;
  double idle_since = wall_seconds();
  while (!stop && (options.max_jobs == 0 || ended < options.max_jobs)) {
    crush::v1::LeaseJobRequest request;
    request.set_worker(options.name);
    request.set_request_id(new_request_id());
    request.set_study(options.study);
    request.set_slurm_job(options.slurm_job);
    Result<crush::v1::LeaseJobResponse> lease = channel.lease_job(request);
    if (!lease)
      return lease.error();
    if (lease->lease_id().empty()) {  // nothing queued now
      if (options.idle_exit > 0.0 && wall_seconds() - idle_since >= options.idle_exit) {
        log->info("no job queued for {:.1f} s; exiting", options.idle_exit);
        break;
      }
      const double until = wall_seconds() + options.poll_interval;
      while (!stop && wall_seconds() < until)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      continue;
    }
    log->info("job {} leased{}", lease->job(),
              lease->checkpoint().empty() ? "" : " (resumes from a checkpoint)");
    JobRun run(channel, *lease, stop, options, *log);
    switch (run.run()) {
      case JobRun::End::kSucceeded:
        ++summary.succeeded;
        log->info("job {} SUCCEEDED", lease->job());
        break;
      case JobRun::End::kFailed:
        ++summary.failed;
        break;
      case JobRun::End::kCancelled:
        ++summary.cancelled;
        log->info("job {} CANCELLED", lease->job());
        break;
      case JobRun::End::kGivenBack:
        ++summary.given_back;
        break;
      case JobRun::End::kLost:
        ++summary.lost;
        log->warn("job {}: lease lost; the job is crushd's again", lease->job());
        break;
    }
    ++ended;
    idle_since = wall_seconds();
  }
  return summary;
}

}  // namespace crush::worker
