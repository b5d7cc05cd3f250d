// `crushd serve`: the long-running service (store + job service + gRPC server) until SIGTERM.
#pragma once

#include <iosfwd>
#include <optional>
#include <string>

#include "slurm/slurm_executor.h"

namespace crush::server {

struct ServeOptions {
  std::string listen = "127.0.0.1:50051";  // loopback by default; TLS and a token for remote use
  std::string database = "crushd.sqlite";
  int workers = 0;  // 0: one per core (--executor local)
  // Who runs the jobs: "local" (in-process workers, the default for one machine), "workers"
  // (`crushd work` processes lease them; none run in this process) or "slurm" (workers in
  // Slurm array tasks that this server submits; the --slurm-* flags).
  std::string executor = "local";
  // --executor slurm. Empty server_address: 127.0.0.1 (loopback --listen) or this host's name,
  // with the bound port; empty work_dir: <db>.slurm; crushd_path: this binary; token_file:
  // --token-file.
  slurm::SlurmOptions slurm;
  double lease_seconds = 30.0;  // s a worker's lease lasts past each heartbeat (remote workers)
  std::optional<std::string> tls_certificate;
  std::optional<std::string> tls_key;
  std::optional<std::string> token_file;  // the bearer token, read from a file (never logged)
  std::optional<std::string> port_file;   // write the bound port here (for port 0)
  double checkpoint_interval = 2.0;       // s of wall clock between checkpoints of a running job
  bool insecure = false;  // allow a non-loopback --listen without TLS and a token (logged)
  double job_wall_limit = 86400.0;  // s of wall clock one job may run (since its start)
  // Of the service log on stderr (one line per study and job transition): trace, debug, info,
  // warn, error or off.
  std::string log_level = "info";
  // The HTTP gateway (metrics, JSON, SSE): none when absent; a bare port means 127.0.0.1:port.
  // Same TLS, token and loopback rules as --listen.
  std::optional<std::string> http_listen;
  std::optional<std::string> http_port_file;  // write the HTTP gateway's bound port here
};

int serve(const ServeOptions& options, std::ostream& out, std::ostream& err);

}  // namespace crush::server
