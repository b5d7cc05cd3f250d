// The gRPC face of the job service: every grpcpp include of the project is under rpc/.
// Handlers are thin: check the caller, convert the request (api_convert/), call
// jobs::JobService, convert the answer or the status.
// Watches are ServerWriteReactors with one write in flight: they read persisted events from the
// store at their own pace and are only nudged by new events, so a slow or stalled watcher never
// blocks a simulation or another watcher (after the gRPC route_guide callback example).
#pragma once

#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "crush/v1/crush_service.grpc.pb.h"
#include "crush/v1/worker_service.grpc.pb.h"
#include "jobs/job_service.h"

namespace crush::rpc {

// Maps a crush::Error to a grpc::Status (the one place that does).
grpc::Status to_grpc(const Error& error);

// The largest request crushd reads: 64 MiB, for checkpoint uploads (replies stay below 4 MiB).
inline constexpr int kMaxReceiveBytes = 64 * 1024 * 1024;

struct ServerOptions {
  std::string listen_address = "127.0.0.1:0";       // host:port; port 0 picks a free one
  std::optional<std::string> tls_certificate_file;  // PEM; with tls_key_file enables TLS
  std::optional<std::string> tls_key_file;
  std::optional<std::string> bearer_token;  // required as "authorization: Bearer <token>"
  // A listener on a non-loopback address needs TLS and a token; `insecure` (crushd serve
  // --insecure) accepts the risk explicitly.
  bool insecure = false;
  int keepalive_time_ms = 20000;  // pings on long watch streams
  int keepalive_timeout_ms = 10000;
};

class Server {
 public:
  // Starts serving `service` (not owned); health (grpc.health.v1) and reflection included.
  static Result<std::unique_ptr<Server>> start(jobs::JobService& service,
                                               const ServerOptions& options);
  ~Server();
  int port() const { return port_; }
  // SIGTERM path: health NOT_SERVING, the job service drains, then the server shuts down.
  void shutdown();
  void wait();

 private:
  Server() = default;
  class Impl;        // CrushService
  class WorkerImpl;  // WorkerService (crushd work)
  std::unique_ptr<Impl> impl_;
  std::unique_ptr<WorkerImpl> worker_impl_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  // Health follows the store: NOT_SERVING while it cannot write (JobService::store_fault).
  std::thread health_thread_;
  std::mutex health_mutex_;
  std::condition_variable health_wake_;
  bool health_stop_ = false;
};

}  // namespace crush::rpc
