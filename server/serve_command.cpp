#include "serve_command.h"

#include <csignal>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <pthread.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <thread>
#include <unistd.h>

#include "access/access.h"
#include "http/http_gateway.h"
#include "jobs/job_service.h"
#include "rpc/grpc_service.h"
#include "storage/database_lock.h"
#include "storage/store.h"
#include "stop_signals.h"
#include "token_file.h"

namespace crush::server {
namespace {

// Writes the port to `path` whole or not at all: into a temporary file beside it, renamed over
// it, so that a client polling for the file never reads half a number. False, with the reason
// on `err` naming the flag, if it cannot be written.
bool write_port_file(const std::string& flag, const std::string& path, int port,
                     std::ostream& err) {
  const std::string temporary = path + ".tmp." + std::to_string(getpid());
  {
    std::ofstream file(temporary, std::ios::trunc);
    file << port << '\n';
    file.flush();
    if (!file) {
      err << "crushd serve: " << flag << ": cannot write " << path << '\n';
      std::error_code ignored;
      std::filesystem::remove(temporary, ignored);
      return false;
    }
  }
  std::error_code ec;
  std::filesystem::rename(temporary, path, ec);
  if (ec) {
    err << "crushd serve: " << flag << ": cannot write " << path << ": " << ec.message() << '\n';
    std::filesystem::remove(temporary, ec);
    return false;
  }
  return true;
}

// The address workers dial: the listen host, or for a wildcard listen this host's name, with
// the bound port (--listen may say port 0).
std::string worker_address(const std::string& listen, int port) {
  std::string host = listen.substr(0, listen.rfind(':'));
  if (host.empty() || host == "0.0.0.0" || host == "[::]") {
    char name[256] = {};
    gethostname(name, sizeof name - 1);
    host = name;
  }
  return host + ":" + std::to_string(port);
}

}  // namespace

int serve(const ServeOptions& options, std::ostream& out, std::ostream& err) {
  // SIGTERM and SIGINT are taken by this thread (sigwait below), never by a handler.
  const sigset_t signals = block_stop_signals();

  rpc::ServerOptions server_options;
  server_options.listen_address = options.listen;
  server_options.tls_certificate_file = options.tls_certificate;
  server_options.tls_key_file = options.tls_key;
  server_options.insecure = options.insecure;
  if (options.insecure && !access::is_loopback_address(options.listen) &&
      !(options.tls_certificate && options.token_file)) {
    err << "crushd serve: WARNING: --insecure: serving " << options.listen
        << (options.tls_certificate ? " with TLS" : " without TLS")
        << (options.token_file ? " with a token" : " without a token")
        << "; anyone who reaches the port can use it" << std::endl;
  }
  if (options.token_file) {
    server_options.bearer_token = read_token_file(*options.token_file, "crushd serve", err);
    if (!server_options.bearer_token)
      return 2;
  }
  // One server per database: the lock is taken before the store is opened (and migrated).
  const std::string holder = storage::DatabaseLock::this_process("crushd serve") + " (--listen " +
                             options.listen + ")";
  Result<std::unique_ptr<storage::DatabaseLock>> lock =
      storage::DatabaseLock::acquire(options.database, holder);
  if (!lock) {
    err << "crushd serve: --db: " << lock.error().message << '\n';
    return 2;
  }
  Result<std::unique_ptr<storage::Store>> store = storage::Store::open(options.database);
  if (!store) {
    err << "crushd serve: --db: " << store.error().message << '\n';
    return 2;
  }
  jobs::ServiceOptions service_options;
  service_options.logger =
      std::make_shared<spdlog::logger>("crushd", std::make_shared<spdlog::sinks::stderr_sink_mt>());
  service_options.logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %l crushd: %v");
  service_options.logger->set_level(spdlog::level::from_str(options.log_level));
  service_options.logger->flush_on(spdlog::level::trace);  // a line is on stderr when it is said
  service_options.lease_holder = holder;
  service_options.checkpoint_interval = options.checkpoint_interval;
  service_options.job_wall_limit = options.job_wall_limit;
  service_options.lease_seconds = options.lease_seconds;
  if (options.executor == "workers" || options.executor == "slurm") {
    service_options.remote_workers = true;
    service_options.workers = 0;  // every job is leased to a `crushd work` process
  } else {
    service_options.workers =
        options.workers > 0 ? options.workers : std::max(1u, std::thread::hardware_concurrency());
  }
  // Declared before the service, which calls it on a cancel, and reset after it.
  std::unique_ptr<slurm::SlurmExecutor> slurm_executor;
  service_options.study_cancelled = [&slurm_executor](const std::string& study_id) {
    if (slurm_executor)
      slurm_executor->study_cancelled(study_id);
  };
  Result<std::unique_ptr<jobs::JobService>> service =
      jobs::JobService::start(**store, service_options);
  if (!service) {
    err << "crushd serve: " << service.error().message << '\n';
    return 1;
  }
  Result<std::unique_ptr<rpc::Server>> server = rpc::Server::start(**service, server_options);
  if (!server) {
    err << "crushd serve: " << server.error().message << '\n';
    return 2;
  }
  if (options.executor == "slurm") {
    slurm::SlurmOptions slurm = options.slurm;
    if (slurm.server_address.empty())
      slurm.server_address = worker_address(options.listen, (*server)->port());
    if (slurm.work_dir.empty())
      slurm.work_dir = std::filesystem::absolute(options.database).string() + ".slurm";
    if (slurm.crushd_path.empty())
      slurm.crushd_path = std::filesystem::read_symlink("/proc/self/exe").string();
    if (slurm.token_file.empty() && options.token_file)
      slurm.token_file = std::filesystem::absolute(*options.token_file).string();
    Result<std::unique_ptr<slurm::SlurmExecutor>> started = slurm::SlurmExecutor::start(
        slurm, [&service] { return (*service)->queued_by_study(); }, service_options.logger);
    if (!started) {
      err << "crushd serve: " << started.error().message << '\n';
      return 2;
    }
    slurm_executor = std::move(started).value();
  }
  std::unique_ptr<http::Gateway> gateway;
  if (options.http_listen) {
    http::GatewayOptions gateway_options;
    gateway_options.listen_address = options.http_listen->find(':') == std::string::npos
                                         ? "127.0.0.1:" + *options.http_listen
                                         : *options.http_listen;
    gateway_options.tls_certificate_file = options.tls_certificate;
    gateway_options.tls_key_file = options.tls_key;
    gateway_options.bearer_token = server_options.bearer_token;
    gateway_options.insecure = options.insecure;
    Result<std::unique_ptr<http::Gateway>> started =
        http::Gateway::start(**service, **store, gateway_options);
    if (!started) {
      err << "crushd serve: " << started.error().message << '\n';
      return 2;
    }
    gateway = std::move(started).value();
    if (options.http_port_file &&
        !write_port_file("--http-port-file", *options.http_port_file, gateway->port(), err))
      return 2;
  }
  if (options.port_file && !write_port_file("--port-file", *options.port_file, (*server)->port(), err))
    return 2;
  out << "crushd serving on port " << (*server)->port() << " (" << options.listen << "), "
      << (options.executor == "slurm" ? "jobs run in Slurm array tasks of crushd work"
          : service_options.remote_workers
              ? "jobs leased to crushd work (lease " + std::to_string(options.lease_seconds) + " s)"
              : std::to_string(service_options.workers) + " workers")
      << ", database " << options.database
      << (server_options.bearer_token ? ", token required" : "")
      << (options.tls_certificate ? ", TLS" : "") << std::endl;
  if (gateway) {
    out << "crushd HTTP gateway on port " << gateway->port() << " ("
        << (options.tls_certificate ? "https" : "http") << "; /metrics, /v1/..., events)"
        << std::endl;
  }

  int received = 0;
  sigwait(&signals, &received);
  out << "crushd: " << (received == SIGTERM ? "SIGTERM" : "SIGINT")
      << ": draining (running jobs checkpoint and resume on the next start)" << std::endl;
  (*service)->drain();  // no new work; running jobs checkpoint and stop
  if (gateway)
    gateway->stop();      // event streams end; clients resume with Last-Event-ID
  (*server)->shutdown();  // health NOT_SERVING; watches end with UNAVAILABLE
  (*server)->wait();
  slurm_executor.reset();  // no more submissions; the tasks stay in Slurm
  server->reset();
  gateway.reset();
  service->reset();  // joins the workers
  (*store)->close();
  out << "crushd: stopped" << std::endl;
  return 0;
}

}  // namespace crush::server
