// worker::WorkerChannel over gRPC: how `crushd work` reaches crushd's WorkerService.
//
// Retries. A call that fails with UNAVAILABLE (crushd restarting, the network), DEADLINE_EXCEEDED
// or RESOURCE_EXHAUSTED (crushd draining: "send it again") is sent again, the same request, with
// a backoff from 0.1 s doubling to 2 s, for at most retry_seconds; the protocol's request ids and
// sequence numbers make a repeated call mean the same (worker_service.proto). FAILED_PRECONDITION
// ("lease lost") and every other code are not retried.
#pragma once

#include <memory>
#include <optional>
#include <string>

#include <grpcpp/grpcpp.h>

#include "crush/v1/worker_service.grpc.pb.h"
#include "worker/worker.h"

namespace crush::rpc {

struct WorkerClientOptions {
  std::string server;                                // crushd's host:port
  std::optional<std::string> token;                  // sent as "authorization: Bearer <token>"
  std::optional<std::string> tls_root_certificates;  // PEM; set: TLS, verified against them
  double call_seconds = 60.0;   // s per attempt (a checkpoint upload can be large)
  double retry_seconds = 60.0;  // s of retrying a transient failure, > 0
};

class WorkerClient final : public worker::WorkerChannel {
 public:
  explicit WorkerClient(WorkerClientOptions options);

  Result<crush::v1::LeaseJobResponse> lease_job(const crush::v1::LeaseJobRequest&) override;
  Result<crush::v1::RenewLeaseResponse> renew_lease(const crush::v1::RenewLeaseRequest&) override;
  Result<crush::v1::ReportResponse> report_progress(
      const crush::v1::ReportProgressRequest&) override;
  Result<crush::v1::ReportResponse> upload_checkpoint(
      const crush::v1::UploadCheckpointRequest&) override;
  Result<crush::v1::ReportResponse> report_result(const crush::v1::ReportResultRequest&) override;

 private:
  template <typename Response, typename Request, typename Method>
  Result<Response> call(const char* name, const Request& request, Method method);

  WorkerClientOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<crush::v1::WorkerService::Stub> stub_;
};

}  // namespace crush::rpc
