// The job service: studies and jobs, a bounded worker pool that runs simulations, events that
// are persisted first and then announced, and the queries behind the API. It knows nothing of
// gRPC (rpc/ adapts it), of the API's messages (api_convert/ converts them, for rpc/ and http/)
// or of SQL (storage/ does that). Its calls take and give the store's rows, the engine's types
// and the plain structs of service_types.h. Events are stored as serialized crush.v1.Event, so
// the one protobuf code left here is that stored format (job_messages.h: the events it writes,
// and the worker protocol's reports that `crushd work` shares); events_after hands out the
// stored rows, and api_convert/ reads them.
//
// Its rooms, one file each:
//   job_service.cpp  the queue and the lifecycle: submit, cancel, delete, restart, drain
//   job_run.cpp      one job's run (JobRun) and the stages every run shares wherever it runs:
//                    begin, build count, finish
//   job_publish.cpp  the one way anything of a job reaches the store and the watchers:
//                    persist (waiting out a store fault), emit, and publish (a batch of
//                    outputs as rows and events)
//   remote_jobs.cpp  jobs leased to `crushd work` processes and their reports
//   job_queries.cpp  the read-only calls
//   study_scene.cpp  a study's scene, parsed and validated once
//
// Store failures. Every failed store call fails the call (its error, which names what failed,
// reaches the caller) or the job (FAILED, with the error); a write of a running job waits
// out a store that cannot write (see persist). Where a failure is only logged, a comment
// says why nothing is lost.
//
// Leases. A worker runs a job only under the job's lease in the store (storage::JobLease). The
// in-process workers hold theirs until the job stops (no deadline: the server's database lock
// says it is alive); a starting server ends the leases its predecessor's workers held.
//
// Life of a job: QUEUED (in the store and the in-memory queue) -> RUNNING on a worker ->
// SUCCEEDED | FAILED | CANCELLED (via CANCELLING). Every state change, series sample, PSD
// snapshot and fracture count is an Event with a gap-free per-study sequence number, written to
// the store before subscribers are told, so a watcher that reconnects from sequence k misses
// nothing and sees nothing twice. Running jobs write checkpoints every few seconds; on restart
// queued jobs run and interrupted ones resume from their last checkpoint, emitting only what
// they had not emitted before the interruption.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <spdlog/spdlog.h>
#include <string>
#include <thread>
#include <vector>

#include "crush/common/result.h"
#include "jobs/job_outputs.h"
#include "jobs/service_types.h"
#include "jobs/snapshot_query.h"
#include "jobs/study_scene.h"
#include "storage/store.h"

namespace crush::v1 {
class Event;  // the stored format of an event (job_messages.h)
}

namespace crush::jobs {

struct ServiceLimits {
  int max_realizations = 1000;  // seeds per study (times sweep values)
  int max_jobs_per_study = 10000;
  int max_queued_jobs = 10000;  // across all studies
  int max_grains = 100000;
  // A listing reply (ListStudies, GetSeries, GetFragments page) ends early when the next item
  // would take it past this many bytes, so that no reply exceeds gRPC's 4 MiB message limit;
  // the next page starts with that item. Default 4 MiB - 64 KiB.
  std::size_t max_reply_bytes = 4 * 1024 * 1024 - 64 * 1024;
};

struct ServiceOptions {
  int workers = 2;  // simulations running at once in this process, >= 1 (>= 0 with remote_workers)
  // Jobs are also leased to `crushd work` processes (LeaseJob; crushd serve --executor workers
  // or slurm). Their leases last lease_seconds (s, > 0) past each heartbeat.
  bool remote_workers = false;
  double lease_seconds = 30.0;
  double checkpoint_interval = 2.0;  // wall-clock seconds between checkpoints of a running job
  // Wall-clock seconds one job may run on a worker since it was (re)started; past it the job is
  // FAILED with stop_reason "wall_time_limit". Default one day; > 0.
  double job_wall_limit = 86400.0;
  ServiceLimits limits;
  // Who this server is, as its job leases name it (storage::JobLease::holder).
  std::string lease_holder = "crushd";
  // Called (from the RPC thread, after the jobs are marked) when a study is cancelled, with
  // its id: the Slurm executor cancels the study's array there. Must not block for long.
  std::function<void(const std::string& study_id)> study_cancelled;
  // One line per study creation and per job transition, with timing; null: spdlog's default
  // logger (crushd serve installs one with its --log-level).
  std::shared_ptr<spdlog::logger> logger;
};

// What the service is doing now, for /metrics: the queue, the running jobs with their last
// series sample, and the watchers (gRPC and HTTP event streams) connected.
struct RunningJobStatus {
  std::string study_id, job_id;
  double progress = 0.0;      // [0, 1], as the Job's progress
  storage::SeriesRow sample;  // the last sample (all zero before the first)
};
struct ServiceStatus {
  int queued = 0;  // jobs waiting for a worker
  std::vector<RunningJobStatus> running;
  int watchers = 0;
};

class JobRun;

class JobService {
 public:
  static Result<std::unique_ptr<JobService>> start(storage::Store& store, ServiceOptions options);
  ~JobService();
  JobService(const JobService&) = delete;
  JobService& operator=(const JobService&) = delete;

  Result<StudyInfo> create_study(const StudyRequest& request);
  Result<StudyInfo> get_study(const std::string& name);
  Result<StudyPage> list_studies(const StudyListQuery& query);
  Result<StudyInfo> cancel_study(const std::string& name);
  Status delete_study(const std::string& name);
  Result<JobInfo> get_job(const std::string& name);
  Result<JobList> list_jobs(const JobListQuery& query);
  Result<SeriesPage> get_series(const SeriesQuery& query);
  Result<DistributionAnswer> get_distribution(const DistributionQuery& query);
  Result<CollapseAnswer> get_collapse(const CollapseQuery& query);
  Result<FragmentPage> get_fragments(const FragmentQuery& query);
  // The same network snapshots measured; the two answers show different parts of it.
  Result<NetworkAnswer> get_anisotropy(const NetworkQuery& query);
  Result<NetworkAnswer> get_coordination(const NetworkQuery& query);

  // ParaView snapshots of a job (outputs.snapshot_interval), kept per job in the store: the
  // index (no documents) and one snapshot with its two VTK XML documents.
  Result<std::vector<storage::VtkSnapshotRow>> vtk_snapshot_index(const std::string& job_name);
  Result<storage::VtkSnapshotRow> vtk_snapshot(const std::string& job_name, int index);

  // Watching. A watch names a study or a job; events_after returns the persisted events after a
  // sequence number (at most `limit`), as stored (api_convert/ reads them as crush.v1.Event);
  // finished() says whether no more can come.
  struct WatchTarget {
    std::string study_id;
    std::string job_id;  // empty: the whole study
  };
  Result<WatchTarget> watch_target(const std::string& name);
  Result<std::vector<storage::EventRow>> events_after(const WatchTarget& target,
                                                      std::int64_t after_sequence, int limit);
  // A study or job that is gone reads as finished; a store that cannot answer, as not yet (the
  // next events_after reports the failure).
  bool finished(const WatchTarget& target);
  // `notify` is called (quickly, from a worker thread) whenever events of the study were
  // persisted or its state changed; it must not block.
  std::uint64_t subscribe(const std::string& study_id, std::function<void()> notify);
  void unsubscribe(std::uint64_t subscription);

  ServiceStatus status();
  // Jobs waiting for a worker, per study id (the Slurm executor submits tasks for them).
  std::map<std::string, int> queued_by_study();

  // --- Workers (`crushd work`; proto/crush/v1/worker_service.proto has the protocol) ---
  // rpc/ converts the protocol's messages. nullopt: no job is queued now.
  Result<std::optional<LeaseGrant>> lease_job(const LeaseRequest& request);
  // The answer to a worker's call: its job was cancelled, and it is to stop.
  struct WorkerAnswer {
    bool cancel = false;
  };
  // What a worker reports when its job ends (ReportResult).
  struct WorkerResult {
    // kSucceeded, kFailed, kCancelled, or kQueued: given back unfinished (the worker stopped).
    storage::JobState state = storage::JobState::kSucceeded;
    std::string error;  // of a FAILED job
    std::string stop_reason;
    std::int64_t step = 0;
    std::int64_t sweep_cap_steps = 0;
    std::vector<std::string> warnings;
    std::vector<storage::FragmentRow> fragments;  // the table of a SUCCEEDED job
  };
  Result<WorkerAnswer> renew_lease(const std::string& lease_id);
  // Each report names its lease and the worker's sequence number; a repeated sequence (a retry
  // after a lost reply) is acknowledged without being applied again.
  Result<WorkerAnswer> report_progress(const std::string& lease_id, std::int64_t sequence,
                                       const JobOutputs& outputs);
  Result<WorkerAnswer> upload_checkpoint(const std::string& lease_id, std::int64_t sequence,
                                         std::int64_t step, std::vector<std::uint8_t> bytes);
  Result<WorkerAnswer> report_result(const std::string& lease_id, std::int64_t sequence,
                                     const WorkerResult& result);

  // Stops taking jobs, checkpoints the running ones and stops them (they stay RUNNING in the
  // store and resume on the next start), and nudges every watcher so that it ends with
  // "reconnect from sequence k". Idempotent.
  void drain();
  bool draining() const { return draining_.load(); }

  // The cause of the last store write that failed, while the store cannot write (disk full,
  // read-only file); nullopt once a write succeeds again. Running jobs pause meanwhile and
  // resume by themselves; the RPC layer reports health NOT_SERVING.
  std::optional<std::string> store_fault() const;

 private:
  friend class JobRun;
  struct QueuedJob {
    std::string study_id;
    std::string job_id;
  };
  struct RunningJob {
    std::string study_id, job_id;
    double started = 0.0;  // wall-clock s when it (re)started here
    ResumePoint recorded;  // what its events hold so far (publish advances it)
    std::atomic<bool> cancel{false};
    std::atomic<bool> stop_for_drain{false};
    // Its final state is stored: status() no longer reports it, though its worker may still be
    // releasing it (a study that reads as finished has no job left in the metrics).
    std::atomic<bool> final{false};
    std::mutex latest_mutex;  // guards the two below (written by the job, read by status())
    double progress = 0.0;
    storage::SeriesRow latest;
  };

  struct JobPage {
    std::string study_id, job_id;
    int page_size;
    std::int64_t after;  // from the page token
  };

  JobService(storage::Store& store, ServiceOptions options);
  // The study of a study or job name with its jobs (all of them, or the one named).
  Result<StudyJobs> study_jobs(const std::string& name);
  // FAILED_PRECONDITION naming the scene field when the job's stage plan keeps no fragment
  // table (GetFragments would otherwise answer an empty table as if nothing broke).
  Status fragment_table_kept(const std::string& study_id, const std::string& job_id);
  struct NetworkRows {
    StudyJobs study;
    std::vector<storage::NetworkRow> rows;  // the network snapshots of its jobs
  };
  Result<NetworkRows> network_rows(const std::string& name);
  struct PsdRows {
    StudyJobs study;
    std::vector<storage::PsdRow> rows;  // the PSD snapshots of its jobs
  };
  Result<PsdRows> psd_rows(const std::string& name);
  // Checks a job name, that the job exists, a page size (default 1000, at most 10000) and a
  // page token (a number from an earlier page; `token_if_empty` when absent).
  Result<JobPage> job_page(const std::string& job_name, int page_size,
                           const std::string& page_token, std::int64_t token_if_empty);
  Status recover();
  void worker_loop();
  // The study's scene (study_scene.h), parsed from the stored row the first time it is asked
  // for, then kept until the study is deleted.
  Result<std::shared_ptr<const StudyScene>> study_scene(const storage::StudyRow& row);
  // Queues a new study's jobs, then emits their QUEUED events.
  Status enqueue_new(const std::string& study_id, const std::vector<storage::JobRow>& jobs);
  // Counts a build in the store; false (the job FAILED, or stopped) past kMaxBuildAttempts
  // builds that never returned.
  bool build_allowed(RunningJob& running, const storage::JobRow& job);

  // The stages of a job's run, wherever it runs.
  struct JobStart {
    storage::JobLease lease;
    storage::JobRow job;     // RUNNING
    crush::v1::Scene scene;  // its seed and sweep value applied
    scene::SceneSpec spec;
  };
  // Leases the job (`wanted`), resolves its scene and marks it RUNNING, and sets what it
  // recorded before (running.recorded). nullopt when it is not run: deleted, leased to another
  // holder, cancelled, a scene or stored record that fails (the job is FAILED), drained; its
  // lease is then released.
  std::optional<JobStart> begin_job(RunningJob& running, storage::JobLease wanted);
  // The job's row and its study's, read when it starts: nullopt when it was deleted, or when
  // the job must stop while the store cannot answer (see persist).
  struct StartRows {
    storage::JobRow job;
    storage::StudyRow study;
  };
  std::optional<StartRows> start_rows(RunningJob& running);
  Status resolve_scene(JobStart& start, const storage::StudyRow& study);
  // What the job's events and snapshots hold (a failed read names itself).
  Result<ResumePoint> resume_point(const std::string& study_id, const std::string& job_id,
                                   const scene::SceneSpec& spec);
  // Publishes a batch: its rows persisted, then its events announced, then the job's row.
  // False when the job must stop: drained or cancelled meanwhile (see persist).
  bool publish(RunningJob& running, storage::JobRow& job, const JobOutputs& outputs);
  bool publish_samples(RunningJob& running, storage::JobRow& job, const JobOutputs& outputs);
  bool publish_snapshots(RunningJob& running, const JobOutputs& outputs);
  // The fragment table, then SUCCEEDED.
  void succeed(RunningJob& running, storage::JobRow job,
               std::vector<storage::FragmentRow> fragments);
  // The final events, then the final row.
  void finish(RunningJob& running, storage::JobRow job, storage::JobState state,
              const std::string& error);
  // After a write that did not happen because the job was drained or cancelled meanwhile.
  void stop_now(RunningJob& running, const storage::JobRow& job);
  void release(const storage::JobLease& lease);
  void requeue(const std::string& study_id, const std::string& job_id);

  // A job leased to a `crushd work` process.
  struct RemoteJob {
    std::string request_id;  // of the LeaseJob that granted it ('' when adopted at a start)
    JobStart start;          // start.lease.expiry_ms guarded by mutex_
    std::shared_ptr<RunningJob> running;
    std::mutex report_mutex;   // one report of the job at a time; guards applied
    std::int64_t applied = 0;  // the highest report sequence applied
    bool built = false;        // a report came: its build returned (guarded by report_mutex)
  };
  // begin_job under a remote lease, registered in remote_ and running_; null if not run.
  std::shared_ptr<RemoteJob> adopt(storage::JobLease wanted, const std::string& request_id,
                                   const std::string& slurm_job);
  // kInternal naming the job when its checkpoint cannot be read.
  Result<LeaseGrant> lease_grant(const RemoteJob& remote);
  Result<std::shared_ptr<RemoteJob>> remote_job(const std::string& lease_id);  // live ones only
  void forget_remote(const RemoteJob& remote);
  void mark_built(RemoteJob& remote);
  Result<WorkerAnswer> on_report(const std::string& lease_id,
                                 const std::function<Result<WorkerAnswer>(RemoteJob&)>& handle);
  Result<WorkerAnswer> apply_report(const std::string& lease_id, std::int64_t sequence,
                                    const std::function<bool(RemoteJob&)>& apply);
  // A ReportResult applied: the job's final state, or queued again when given back.
  Result<WorkerAnswer> end_remote(RemoteJob& remote, const std::string& lease_id,
                                  std::int64_t sequence, const WorkerResult& result);
  void reap_expired_leases();
  // Runs one store write of a running job until it succeeds, retrying every
  // kStoreRetrySeconds while the store fails (and recording the fault). False when the job
  // must stop without it: drained, or cancelled unless the write is `final`. The reads a job
  // cannot start without (start_rows) wait the same way.
  bool persist(const RunningJob& running, bool final, const std::function<Status()>& write);
  static constexpr double kStoreRetrySeconds = 0.5;
  Status emit(const std::string& study_id, const std::string& job_id, crush::v1::Event event);
  // Several events of a job in one store write, in order (all or none are persisted).
  Status emit_all(const std::string& study_id, const std::string& job_id,
                  std::vector<crush::v1::Event> events);
  void notify(const std::string& study_id);
  Result<StudyInfo> study_info(const storage::StudyRow& row);
  JobInfo job_info(const storage::JobRow& row);

  storage::Store& store_;
  ServiceOptions options_;
  std::shared_ptr<spdlog::logger> log_;
  std::atomic<bool> draining_{false};
  std::mutex mutex_;
  std::condition_variable work_available_;
  std::deque<QueuedJob> queue_;
  std::map<std::string, std::shared_ptr<RunningJob>> running_;  // "study/job"
  std::map<std::string, std::shared_ptr<RemoteJob>> remote_;    // by lease id
  std::map<std::string, std::string> lease_requests_;           // LeaseJob request id -> lease id
  std::map<std::string, std::string> slurm_jobs_;  // "study/job" -> Slurm task of its worker
  // The leases that ended by a ReportResult (-> its sequence), so that a retried result is
  // acknowledged rather than refused as "lease lost"; the last kRememberedResults of them.
  void remember_result(const std::string& lease_id, std::int64_t sequence);
  static constexpr std::size_t kRememberedResults = 10000;
  std::map<std::string, std::int64_t> ended_leases_;
  std::deque<std::string> ended_order_;
  std::vector<std::thread> workers_;
  std::thread lease_reaper_;
  bool stopping_ = false;

  std::mutex subscribers_mutex_;
  std::uint64_t next_subscription_ = 1;
  std::map<std::uint64_t, std::pair<std::string, std::function<void()>>> subscribers_;
  mutable std::mutex fault_mutex_;
  std::optional<std::string> store_fault_;
  std::mutex emit_mutex_;  // one writer of events at a time keeps sequences in emit order
  std::mutex scenes_mutex_;
  std::map<std::string, std::shared_ptr<const StudyScene>> scenes_;  // by study id
};

// "studies/{s}" -> s, "studies/{s}/jobs/{j}" -> (s, j); errors name the expected form.
Result<std::pair<std::string, std::string>> parse_name(const std::string& name);

}  // namespace crush::jobs
