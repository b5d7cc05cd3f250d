// crushd serve --executor slurm: queued jobs run in Slurm array tasks (docs/cluster.md).
//
// crushd leases jobs to `crushd work` processes (worker/worker.h); this executor only makes
// sure there are such processes, as Slurm array tasks, and never runs a job itself:
//   1. every poll_interval s it asks the job service how many jobs each study has queued;
//   2. a study with queued jobs and no live array gets one: sbatch of a generated batch script
//      (batch_script) with ceil(queued / jobs_per_task) tasks, at most max_parallel running;
//      each task runs `crushd work --study ... --max-jobs jobs_per_task --idle-exit ...`,
//      since Slurm starts tasks in waves of about a second and a job may take less;
//   3. squeue follows each array; one that left the queue is forgotten, and a study whose
//      jobs are still queued then (a task was scancelled, hit its time limit, lost its node:
//      its lease expired or it gave the job back) gets a new array at the next poll;
//   4. a cancelled study has its arrays scancelled (SIGTERM: the workers end their jobs).
// An array lives per study, so that scancel of a study never touches another's work, and
// the Slurm task of a running job is shown beside it (Job.slurm_job, from its worker's lease).
// Nothing here knows of gRPC or SQLite: the job service is two functions.
#pragma once

#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <spdlog/spdlog.h>
#include <string>
#include <thread>
#include <vector>

#include "crush/common/result.h"

namespace crush::slurm {

struct SlurmOptions {
  std::string partition;                // sbatch --partition; empty: the cluster's default
  std::string account;                  // sbatch --account; empty: the user's default
  std::string time_limit = "01:00:00";  // sbatch --time per array task: minutes, [D-]HH:MM:SS
  int cpus_per_task = 1;                // sbatch --cpus-per-task, [1, 1024]
  int max_parallel = 0;                 // array tasks running at once (--array=...%K); 0: no limit
  int jobs_per_task = 4;                // jobs one task runs before it ends, [1, 10000]
  double idle_exit = 10.0;              // s a task waits for another job of its study, (0, 3600]
  std::string server_address;           // host:port the workers dial (the login node's name)
  std::string token_file;               // the workers' --token-file; empty: none
  std::string crushd_path;              // crushd as the compute nodes see it
  std::string work_dir;                 // batch scripts and task logs (shared across nodes)
  std::string slurm_bin_dir;            // where sbatch, squeue and scancel are; empty: $PATH
  double poll_interval = 2.0;           // s between polls, (0, 600]
};

// An error naming the flag (--slurm-...) and its allowed values; values go into a shell script,
// so quotes, newlines and spaces are refused where Slurm takes none.
Status validate(const SlurmOptions& options);

// The batch script of one study's array of `tasks` tasks.
std::string batch_script(const SlurmOptions& options, const std::string& study_id, int tasks);

// What the executor knows of one array, for logs, /metrics and the tests.
struct ArrayStatus {
  std::string slurm_job;  // the array's job id
  std::string study_id;
  int tasks = 0;
  std::map<std::string, int> task_states;  // squeue's state -> tasks (PENDING, RUNNING, ...)
};

class SlurmExecutor {
 public:
  using QueuedByStudy = std::function<std::map<std::string, int>()>;
  // Starts polling. Checks the options (validate) and that sbatch can be run.
  static Result<std::unique_ptr<SlurmExecutor>> start(SlurmOptions options,
                                                      QueuedByStudy queued_by_study,
                                                      std::shared_ptr<spdlog::logger> logger);
  // Stops polling. Tasks stay in Slurm: their workers report to the next crushd on the same
  // address, or give up and end.
  ~SlurmExecutor();
  SlurmExecutor(const SlurmExecutor&) = delete;
  SlurmExecutor& operator=(const SlurmExecutor&) = delete;

  // Its arrays are scancelled at the next poll, which comes at once; none is submitted for it
  // again. Quick: callable from an RPC thread.
  void study_cancelled(const std::string& study_id);
  std::vector<ArrayStatus> arrays();

 private:
  SlurmExecutor(SlurmOptions options, QueuedByStudy queued_by_study,
                std::shared_ptr<spdlog::logger> logger);
  void poll_loop();
  void cancel_arrays();
  void follow_arrays();
  void submit_arrays();
  std::string tool(const std::string& name) const;

  SlurmOptions options_;
  QueuedByStudy queued_by_study_;
  std::shared_ptr<spdlog::logger> log_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::vector<ArrayStatus> arrays_;     // live ones
  std::set<std::string> cancelled_;     // study ids: never submitted again
  std::vector<std::string> to_cancel_;  // study ids whose arrays the next poll scancels
  std::thread poller_;
};

}  // namespace crush::slurm
