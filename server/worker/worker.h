// `crushd work`: a worker process that runs jobs of a crushd (proto/crush/v1/worker_service.proto
// has the protocol, docs/cluster.md the picture).
//
// One job at a time, in five stages:
//   1. lease   LeaseJob; nothing queued: ask again every poll_interval s;
//   2. build   the scene the lease carries (its seed and sweep value applied), then report once
//              at once, so crushd knows the build returned (it counts builds that kill workers);
//   3. resume  from the checkpoint the lease carries, if any; what the job recorded before the
//              interruption is left out of the reports (jobs::OutputCollector);
//   4. run     step; report what the run produced every report_interval s (and at once for a
//              PSD or ParaView snapshot); every checkpoint_interval s, report, then upload a
//              checkpoint: a checkpoint never gets ahead of what crushd recorded;
//   5. end     ReportResult: SUCCEEDED with the fragment table, FAILED with the reason,
//              CANCELLED when crushd said so, or QUEUED (given back, after a last checkpoint)
//              when the worker is stopped.
// A heartbeat thread renews the lease every lease_seconds / 3. A lease that is lost (crushd
// gave the job to another worker after a missed deadline) ends the job here without a report.
// The worker writes nothing itself: crushd is the only writer of its store.
#pragma once

#include <atomic>
#include <memory>
#include <spdlog/spdlog.h>
#include <string>

#include "crush/common/result.h"
#include "crush/v1/worker_service.pb.h"

namespace crush::worker {

// The calls a worker makes. rpc/worker_client.h makes them over gRPC, retrying transient
// failures with the same request (the protocol makes retries harmless). An error with
// kFailedPrecondition means the lease is lost; any other is final for the call.
class WorkerChannel {
 public:
  virtual ~WorkerChannel() = default;
  virtual Result<crush::v1::LeaseJobResponse> lease_job(const crush::v1::LeaseJobRequest&) = 0;
  virtual Result<crush::v1::RenewLeaseResponse> renew_lease(
      const crush::v1::RenewLeaseRequest&) = 0;
  virtual Result<crush::v1::ReportResponse> report_progress(
      const crush::v1::ReportProgressRequest&) = 0;
  virtual Result<crush::v1::ReportResponse> upload_checkpoint(
      const crush::v1::UploadCheckpointRequest&) = 0;
  virtual Result<crush::v1::ReportResponse> report_result(
      const crush::v1::ReportResultRequest&) = 0;
};

struct WorkerOptions {
  std::string name;               // as leases name the worker: "crushd work pid 12 on node1"
  std::string study;              // studies/{study}: lease only its jobs; empty: any study
  std::string slurm_job;          // the Slurm task the worker runs in ("{array}_{task}"), or empty
  int max_jobs = 0;               // jobs to run, then exit; 0: no limit (`--once`: 1)
  double idle_exit = 0.0;         // s without a queued job before exiting; 0: never
  double poll_interval = 1.0;     // s between LeaseJob calls while nothing is queued
  double report_interval = 0.25;  // s of wall clock between progress reports
  std::shared_ptr<spdlog::logger> logger;  // null: spdlog's default
};

// What the worker did, for its exit line and the tests.
struct WorkerSummary {
  int succeeded = 0;
  int failed = 0;
  int cancelled = 0;
  int given_back = 0;  // stopped mid-job: the job went back to the queue
  int lost = 0;        // the lease was lost (or crushd stopped answering) mid-job
};

// Runs jobs until `stop` becomes true (SIGTERM: the running job is given back), max_jobs have
// ended, or idle_exit passed without work. An error when crushd refuses the worker (a wrong
// token, a server that does not lease jobs) or cannot be reached.
Result<WorkerSummary> run_worker(WorkerChannel& channel, const WorkerOptions& options,
                                 const std::atomic<bool>& stop);

}  // namespace crush::worker
