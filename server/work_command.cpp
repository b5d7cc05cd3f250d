#include "work_command.h"

#include <atomic>
#include <csignal>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <ostream>
#include <pthread.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <thread>
#include <unistd.h>

#include "rpc/worker_client.h"
#include "stop_signals.h"
#include "token_file.h"
#include "worker/worker.h"

namespace crush::server {
namespace {

// The Slurm task this process runs in, as squeue and scancel name it: "{array job}_{task}",
// "{job}" outside an array, empty outside Slurm.
std::string slurm_job() {
  const char* array = std::getenv("SLURM_ARRAY_JOB_ID");
  const char* task = std::getenv("SLURM_ARRAY_TASK_ID");
  if (array && task)
    return std::string(array) + "_" + task;
  const char* job = std::getenv("SLURM_JOB_ID");
  return job ? job : "";
}

// "crushd work pid 12 on node1 (slurm 345_2)": who holds a lease, in crushd's log and store.
std::string worker_name(const std::string& slurm) {
  char host[256] = {};
  gethostname(host, sizeof host - 1);
  std::string name = "crushd work pid " + std::to_string(getpid()) + " on " + host;
  return slurm.empty() ? name : name + " (slurm " + slurm + ")";
}

}  // namespace

int work(const WorkOptions& options, std::ostream& out, std::ostream& err) {
  // SIGTERM (Slurm's scancel, systemd) and SIGINT end the worker through a sigwait thread.
  const sigset_t signals = block_stop_signals();

  rpc::WorkerClientOptions client_options;
  client_options.server = options.server;
  if (options.token_file) {
    client_options.token = read_token_file(*options.token_file, "crushd work", err);
    if (!client_options.token)
      return 2;
  }
  if (options.tls_ca_file) {
    std::ifstream file(*options.tls_ca_file);
    if (!file) {
      err << "crushd work: --tls-ca: cannot read " << *options.tls_ca_file << '\n';
      return 2;
    }
    client_options.tls_root_certificates =
        std::string(std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>());
  }
  rpc::WorkerClient client(client_options);

  worker::WorkerOptions worker_options;
  worker_options.slurm_job = slurm_job();
  worker_options.name = worker_name(worker_options.slurm_job);
  worker_options.study = options.study;
  worker_options.max_jobs = options.once ? 1 : options.max_jobs;
  worker_options.idle_exit = options.idle_exit;
  worker_options.poll_interval = options.poll_interval;
  worker_options.logger =
      std::make_shared<spdlog::logger>("work", std::make_shared<spdlog::sinks::stderr_sink_mt>());
  worker_options.logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %l crushd work: %v");
  worker_options.logger->set_level(spdlog::level::from_str(options.log_level));
  worker_options.logger->flush_on(spdlog::level::trace);

  std::atomic<bool> stop{false};
  std::thread signal_waiter([&] {
    int received = 0;
    sigwait(&signals, &received);
    if (received == SIGTERM || received == SIGINT) {
      worker_options.logger->info("{}: giving the running job back",
                                  received == SIGTERM ? "SIGTERM" : "SIGINT");
    }
    stop = true;
  });
  out << worker_options.name << ": working for " << options.server << std::endl;
  Result<worker::WorkerSummary> summary = worker::run_worker(client, worker_options, stop);
  if (!stop) {  // ended by itself: wake the signal thread with a signal it takes
    pthread_kill(signal_waiter.native_handle(), SIGTERM);
  }
  signal_waiter.join();
  if (!summary) {
    err << "crushd work: " << summary.error().message << '\n';
    return summary.error().code == ErrorCode::kResourceExhausted ? 1 : 2;
  }
  out << "crushd work: stopped; " << summary->succeeded << " succeeded, " << summary->failed
      << " failed, " << summary->cancelled << " cancelled, " << summary->given_back
      << " given back, " << summary->lost << " lost" << std::endl;
  return 0;
}

}  // namespace crush::server
