#include "slurm/slurm_executor.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "slurm/command.h"

namespace crush::slurm {
namespace {

constexpr double kCommandSeconds = 30.0;  // s an sbatch, squeue or scancel may take

bool has_any(const std::string& value, const char* characters) {
  return value.find_first_of(characters) != std::string::npos;
}

// Single-quoted for the shell (validate refuses values with a quote).
std::string quoted(const std::string& value) {
  return "'" + value + "'";
}

// The job id sbatch --parsable prints: "123" or "123;cluster".
std::string parsable_job_id(const std::string& out) {
  std::string id = out.substr(0, out.find_first_of(";\n"));
  return id.find_first_not_of("0123456789") == std::string::npos ? id : "";
}

}  // namespace

Status validate(const SlurmOptions& o) {
  const char* unsafe = " \t\r\n'\"\\$`;&|<>";
  if (has_any(o.partition, unsafe))
    return Error::invalid_argument("--slurm-partition: a partition name, no spaces or quotes");
  if (has_any(o.account, unsafe))
    return Error::invalid_argument("--slurm-account: an account name, no spaces or quotes");
  if (o.time_limit.empty() || o.time_limit.find_first_not_of("0123456789:-") != std::string::npos)
    return Error::invalid_argument(
        "--slurm-time: minutes or [D-]HH:MM:SS (digits, ':' and '-'), got '" + o.time_limit + "'");
  if (o.cpus_per_task < 1 || o.cpus_per_task > 1024)
    return Error::invalid_argument("--slurm-cpus-per-task: must be in [1, 1024]");
  if (o.max_parallel < 0 || o.max_parallel > 100000)
    return Error::invalid_argument("--slurm-max-parallel: must be in [0, 100000] (0: no limit)");
  if (o.jobs_per_task < 1 || o.jobs_per_task > 10000)
    return Error::invalid_argument("--slurm-jobs-per-task: must be in [1, 10000]");
  if (!(o.idle_exit > 0.0 && o.idle_exit <= 3600.0))
    return Error::invalid_argument("--slurm-idle-exit: must be in (0, 3600] s");
  if (!(o.poll_interval > 0.0 && o.poll_interval <= 600.0))
    return Error::invalid_argument("--slurm-poll-interval: must be in (0, 600] s");
  if (o.server_address.empty() || has_any(o.server_address, unsafe))
    return Error::invalid_argument(
        "--slurm-server-address: host:port the compute nodes reach crushd on, no spaces");
  for (const auto& [flag, path] :
       {std::pair{"--token-file", o.token_file}, std::pair{"crushd path", o.crushd_path},
        std::pair{"--slurm-work-dir", o.work_dir}, std::pair{"--slurm-bin-dir", o.slurm_bin_dir}}) {
    if (has_any(path, "\r\n'"))
      return Error::invalid_argument(std::string(flag) + ": a path without quotes or newlines");
  }
  if (o.crushd_path.empty() || o.work_dir.empty())
    return Error::invalid_argument(
        "slurm executor: the crushd path and work directory are required");
  return Status::Ok();
}

std::string batch_script(const SlurmOptions& o, const std::string& study_id, int tasks) {
  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "# Written by crushd serve --executor slurm for studies/" << study_id << ".\n"
    << "# Each array task runs one crushd work, which leases up to " << o.jobs_per_task
    << " jobs of the study\n"
    << "# from crushd at " << o.server_address
    << " and reports every result there (crushd is the only writer of its store).\n"
    << "# A task that ends early (scancel, time limit, node failure) loses nothing: its job is\n"
    << "# given back, or queued again when its lease expires, and resumes from its checkpoint.\n"
    << "#SBATCH --job-name=crush-" << study_id << '\n'
    << "#SBATCH --array=0-" << tasks - 1;
  if (o.max_parallel > 0)
    s << '%' << o.max_parallel;
  s << '\n'
    << "#SBATCH --cpus-per-task=" << o.cpus_per_task << '\n'
    << "#SBATCH --time=" << o.time_limit << '\n';
  if (!o.partition.empty())
    s << "#SBATCH --partition=" << o.partition << '\n';
  if (!o.account.empty())
    s << "#SBATCH --account=" << o.account << '\n';
  s << "#SBATCH --output=" << o.work_dir << "/" << study_id << "/task-%A_%a.log\n"
    << "exec " << quoted(o.crushd_path) << " work --server " << o.server_address
    << " --study studies/" << study_id << " --max-jobs " << o.jobs_per_task << " --idle-exit "
    << o.idle_exit << " --poll-interval 0.5";
  if (!o.token_file.empty())
    s << " --token-file " << quoted(o.token_file);
  s << '\n';
  return s.str();
}

SlurmExecutor::SlurmExecutor(SlurmOptions options, QueuedByStudy queued_by_study,
                             std::shared_ptr<spdlog::logger> logger)
    : options_(std::move(options)),
      queued_by_study_(std::move(queued_by_study)),
      log_(logger ? std::move(logger) : spdlog::default_logger()) {}

Result<std::unique_ptr<SlurmExecutor>> SlurmExecutor::start(
    SlurmOptions options, QueuedByStudy queued_by_study, std::shared_ptr<spdlog::logger> logger) {
  if (Status valid = validate(options); !valid)
    return valid.error();
  std::unique_ptr<SlurmExecutor> executor(
      new SlurmExecutor(std::move(options), std::move(queued_by_study), std::move(logger)));
  Result<CommandOutput> version = run_command({executor->tool("sbatch"), "--version"}, 10.0);
  if (!version || version->exit_code != 0) {
    return Error{ErrorCode::kFailedPrecondition,
                 "--executor slurm: sbatch --version failed: " +
                     (version ? version->err : version.error().message)};
  }
  std::error_code made;
  std::filesystem::create_directories(executor->options_.work_dir, made);
  if (made) {
    return Error::invalid_argument("--slurm-work-dir: cannot create " +
                                   executor->options_.work_dir + ": " + made.message());
  }
  executor->log_->info("slurm executor: {}; arrays of {} jobs per task, scripts and logs in {}",
                       version->out.substr(0, version->out.find('\n')),
                       executor->options_.jobs_per_task, executor->options_.work_dir);
  executor->poller_ = std::thread([raw = executor.get()] { raw->poll_loop(); });
  return executor;
}

SlurmExecutor::~SlurmExecutor() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  if (poller_.joinable())
    poller_.join();
}

std::string SlurmExecutor::tool(const std::string& name) const {
  return options_.slurm_bin_dir.empty() ? name : options_.slurm_bin_dir + "/" + name;
}

void SlurmExecutor::study_cancelled(const std::string& study_id) {
  {
    std::lock_guard lock(mutex_);
    cancelled_.insert(study_id);
    to_cancel_.push_back(study_id);
  }
  wake_.notify_all();
}

std::vector<ArrayStatus> SlurmExecutor::arrays() {
  std::lock_guard lock(mutex_);
  return arrays_;
}

void SlurmExecutor::poll_loop() {
  std::unique_lock lock(mutex_);
  while (!stopping_) {
    lock.unlock();
    cancel_arrays();
    follow_arrays();
    submit_arrays();
    lock.lock();
    wake_.wait_for(lock, std::chrono::duration<double>(options_.poll_interval),
                   [this] { return stopping_ || !to_cancel_.empty(); });
  }
}

void SlurmExecutor::cancel_arrays() {
  std::vector<std::string> ids;
  {
    std::lock_guard lock(mutex_);
    for (const std::string& study : to_cancel_) {
      for (const ArrayStatus& array : arrays_) {
        if (array.study_id == study)
          ids.push_back(array.slurm_job);
      }
    }
    to_cancel_.clear();
  }
  for (const std::string& id : ids) {
    Result<CommandOutput> done = run_command({tool("scancel"), id}, kCommandSeconds);
    if (!done || done->exit_code != 0) {
      log_->warn("slurm executor: scancel {} failed: {}", id,
                 done ? done->err : done.error().message);
    } else {
      log_->info("slurm executor: scancel {} (its study was cancelled)", id);
    }
  }
}

// squeue -h -j ID -o "%i %T": one line per task or range of pending tasks ("12_[3-5%2] PENDING").
void SlurmExecutor::follow_arrays() {
  std::vector<ArrayStatus> arrays;
  {
    std::lock_guard lock(mutex_);
    arrays = arrays_;
  }
  std::vector<ArrayStatus> live;
  for (ArrayStatus array : arrays) {
    Result<CommandOutput> listed =
        run_command({tool("squeue"), "-h", "-j", array.slurm_job, "-o", "%i %T"}, kCommandSeconds);
    if (!listed) {
      log_->warn("slurm executor: squeue: {}", listed.error().message);
      live.push_back(array);  // unknown: kept, so that no second array is submitted
      continue;
    }
    if (listed->exit_code != 0 && listed->err.find("Invalid job id") == std::string::npos) {
      log_->warn("slurm executor: squeue -j {} failed: {}", array.slurm_job, listed->err);
      live.push_back(array);
      continue;
    }
    array.task_states.clear();
    std::istringstream lines(listed->out);
    std::string task, state;
    while (lines >> task >> state)
      ++array.task_states[state];
    if (array.task_states.empty()) {
      log_->info("slurm executor: array {} of studies/{} has left the queue", array.slurm_job,
                 array.study_id);
      continue;
    }
    live.push_back(array);
  }
  std::lock_guard lock(mutex_);
  // Arrays submitted meanwhile are none: only this thread submits.
  arrays_ = std::move(live);
}

void SlurmExecutor::submit_arrays() {
  const std::map<std::string, int> queued = queued_by_study_();
  for (const auto& [study_id, count] : queued) {
    {
      std::lock_guard lock(mutex_);
      if (count <= 0 || cancelled_.count(study_id) > 0)
        continue;
      bool covered = false;
      for (const ArrayStatus& array : arrays_)
        covered = covered || array.study_id == study_id;
      if (covered)
        continue;
    }
    const int tasks = (count + options_.jobs_per_task - 1) / options_.jobs_per_task;
    const std::filesystem::path dir = std::filesystem::path(options_.work_dir) / study_id;
    std::error_code made;
    std::filesystem::create_directories(dir, made);
    const std::filesystem::path script = dir / "array.sbatch";
    {
      std::ofstream file(script);
      file << batch_script(options_, study_id, tasks);
      if (!file) {
        log_->error("slurm executor: cannot write {}", script.string());
        continue;
      }
    }
    Result<CommandOutput> submitted =
        run_command({tool("sbatch"), "--parsable", script.string()}, kCommandSeconds);
    const std::string id = submitted ? parsable_job_id(submitted->out) : "";
    if (!submitted || submitted->exit_code != 0 || id.empty()) {
      log_->error("slurm executor: sbatch {} failed: {}", script.string(),
                  submitted ? submitted->err + submitted->out : submitted.error().message);
      continue;  // tried again at the next poll
    }
    log_->info("slurm executor: studies/{}: {} queued jobs, array {} of {} tasks ({} jobs each)",
               study_id, count, id, tasks, options_.jobs_per_task);
    std::lock_guard lock(mutex_);
    arrays_.push_back({id, study_id, tasks, {}});
  }
}

}  // namespace crush::slurm
