// `crushd work --server ADDR`: a worker process that leases jobs from a crushd and runs them
// (worker/worker.h), until SIGTERM or SIGINT (the running job is given back), --max-jobs jobs,
// or --idle-exit seconds without a queued job.
#pragma once

#include <iosfwd>
#include <optional>
#include <string>

namespace crush::server {

struct WorkOptions {
  std::string server;                      // crushd's host:port
  std::optional<std::string> token_file;   // the server's bearer token
  std::optional<std::string> tls_ca_file;  // PEM roots: TLS to crushd, verified
  std::string study;                       // studies/{study}: only its jobs; empty: any
  bool once = false;                       // --max-jobs 1
  int max_jobs = 0;                        // 0: no limit
  double idle_exit = 0.0;                  // s without a queued job before exiting; 0: never
  double poll_interval = 1.0;              // s between lease requests while nothing is queued
  std::string log_level = "info";
};

// Exit code: 0 done or stopped; 2 a bad option, or crushd refused the worker (wrong token, a
// server that does not lease jobs); 1 crushd could not be reached.
int work(const WorkOptions& options, std::ostream& out, std::ostream& err);

}  // namespace crush::server
