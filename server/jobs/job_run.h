// JobRun: one job's run on an in-process worker of JobService, from its lease to its final
// state. Its stages, in order, one method each:
//   1. begin    lease the job, resolve its scene, mark it RUNNING (JobService::begin_job)
//   2. build    count the build in the store, build the simulation, end the count
//   3. resume   restore the job's checkpoint, if it has one
//   4. step     advance the simulation and publish what it produced, until it is done, the
//               job is cancelled or drained, or it runs past the wall-clock limit
//   5. checkpoint, every ServiceOptions::checkpoint_interval seconds of wall clock
//   6. succeed  the fragment table, then SUCCEEDED
// A stage that ends the job (FAILED, CANCELLED) or stops it (drained: it stays RUNNING and
// resumes on the next start) returns false, and run() ends there. A `crushd work` process runs
// the same stages in worker/worker.cpp and reports them (remote_jobs.cpp).
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "crush/scene/simulation.h"
#include "jobs/job_outputs.h"
#include "jobs/job_service.h"

namespace crush::jobs {

class JobRun {
 public:
  // Registers the job as running (a cancel or a drain finds it there).
  JobRun(JobService& service, const std::string& study_id, const std::string& job_id);
  // Releases its lease and forgets it.
  ~JobRun();
  JobRun(const JobRun&) = delete;
  JobRun& operator=(const JobRun&) = delete;

  void run();

 private:
  bool begin();
  std::unique_ptr<scene::Simulation> build();
  bool resume(scene::Simulation& sim);
  bool step(scene::Simulation& sim, OutputCollector& collector);
  // Why the service ends this run, if it does: "cancelled" or the wall-clock limit's reason.
  std::optional<std::string> ended_from_outside() const;
  bool checkpoint(scene::Simulation& sim);
  void succeed(const scene::Simulation& sim);
  // Ends the job FAILED with `error`, its row recording where the run stood.
  void fail(const scene::Simulation& sim, const std::string& stop_reason, const std::string& error);

  JobService& service_;
  std::string key_, label_;
  std::shared_ptr<JobService::RunningJob> running_;
  std::optional<JobService::JobStart> start_;
  double started_ = 0.0;          // wall-clock s when stepping started
  double last_checkpoint_ = 0.0;  // wall-clock s
};

}  // namespace crush::jobs
