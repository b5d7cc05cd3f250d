// The HTTP face of crushd (crushd serve --http-listen): Prometheus metrics, the API's read
// routes as JSON in the proto3 JSON mapping, and the event log as Server-Sent Events. Every
// cpp-httplib include of the project is under http/.
//
//   GET /                                         the live page (web/, embedded; no token)
//   GET /web/app.js, /web/style.css               its script and style sheet
//   GET /metrics                                  Prometheus text (metrics.h)
//   GET /v1/studies[?pageSize&pageToken&stateFilter]          ListStudiesResponse
//   GET /v1/studies/{s}                           Study
//   GET /v1/studies/{s}/jobs                      ListJobsResponse
//   GET /v1/studies/{s}/jobs/{j}/series[?pageSize&pageToken]  GetSeriesResponse
//   GET /v1/studies/{s}/jobs/{j}/fragments[?pageSize&pageToken]  GetFragmentsResponse
//   GET /v1/studies/{s}[/jobs/{j}]/distribution?height=H|load=L[&bins=B]  Distribution
//   GET /v1/studies/{s}[/jobs/{j}]/events         text/event-stream
//   GET /v1/studies/{s}/jobs/{j}/snapshots        the job's ParaView snapshots (JSON listing)
//   GET .../snapshots/series.pvd, .../snapshots/grains_000000.vtp, .../contacts_000000.vtp
//                                                 the documents (outputs.snapshot_interval)
//
// Query parameters are the request message's fields in their JSON names, so a bad one gets
// protobuf's message naming it; errors come back as {"error": {"code", "status", "message"}}
// with the HTTP status of the error's kind (one map, http_status()). Requests and replies are
// converted to and from the job service's types by api_convert/, as the gRPC handlers' are, so
// a route's JSON is the gRPC reply printed.
//
// Events. Each SSE event is one crush.v1.Event: "id:" is the study's sequence number, "data:"
// the event's JSON. A client resumes with the Last-Event-ID header (or ?after=K); it gets the
// events after K, the same ones and in the same order as WatchStudy / WatchJob. When the study or
// job is finished and every event was sent, an "end" event closes the stream. Each stream reads
// the store at its own pace and is only nudged by new events, like a gRPC watch, so a stalled
// reader holds up no job and no other client: its writes time out (write_timeout_seconds) and
// its connection is dropped, and it can resume from the last id it saw. Streams are limited
// (max_event_streams) so that they never take every thread of the server's pool.
//
// Access follows the gRPC port's rules (access/access.h): loopback unless TLS and a token are
// set (or insecure), and with a token every route but the page's files needs
// "Authorization: Bearer <token>" (the page asks the user for it and sends it).
#pragma once

#include <atomic>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "jobs/job_service.h"
#include "storage/store.h"

namespace crush::http {

struct GatewayOptions {
  std::string listen_address = "127.0.0.1:0";       // host:port, [v6]:port; port 0 picks a free one
  std::optional<std::string> tls_certificate_file;  // PEM; with tls_key_file serves HTTPS
  std::optional<std::string> tls_key_file;
  std::optional<std::string> bearer_token;  // already normalised (access::normalized_token)
  bool insecure = false;                    // allow a non-loopback address without TLS and token
  int max_event_streams = 32;               // SSE streams at once; more get 503
  int write_timeout_seconds = 5;            // a client that takes no bytes for this long is dropped
  int keepalive_seconds = 15;               // an SSE comment line this often keeps proxies open
};

class Gateway {
 public:
  // Binds and starts serving on its own threads. `service` and `store` are not owned.
  static Result<std::unique_ptr<Gateway>> start(jobs::JobService& service, storage::Store& store,
                                                const GatewayOptions& options);
  ~Gateway();  // stop()
  Gateway(const Gateway&) = delete;
  Gateway& operator=(const Gateway&) = delete;

  int port() const { return port_; }
  // Ends every event stream and stops serving. Idempotent.
  void stop();

  class Impl;

 private:
  Gateway() = default;
  std::unique_ptr<Impl> impl_;
  std::thread thread_;
  int port_ = 0;
};

}  // namespace crush::http
