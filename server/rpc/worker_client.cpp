#include "rpc/worker_client.h"

#include <algorithm>
#include <chrono>
#include <thread>

namespace crush::rpc {
namespace {

bool transient(grpc::StatusCode code) {
  return code == grpc::StatusCode::UNAVAILABLE || code == grpc::StatusCode::DEADLINE_EXCEEDED ||
         code == grpc::StatusCode::RESOURCE_EXHAUSTED;
}

// The one mapping of a failed worker call back to an Error (FAILED_PRECONDITION stays itself:
// the worker reads it as "lease lost").
Error from_grpc(const grpc::Status& status, const std::string& server, const char* call) {
  const std::string said = "crushd at " + server + ": " + call + ": " + status.error_message();
  switch (status.error_code()) {
    case grpc::StatusCode::FAILED_PRECONDITION:
      return {ErrorCode::kFailedPrecondition, said};
    case grpc::StatusCode::UNAUTHENTICATED:
    case grpc::StatusCode::PERMISSION_DENIED:
      return Error::invalid_argument(said + " (--token-file: is it the server's token?)");
    case grpc::StatusCode::INVALID_ARGUMENT:
      return Error::invalid_argument(said);
    case grpc::StatusCode::NOT_FOUND:
      return {ErrorCode::kNotFound, said};
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::DEADLINE_EXCEEDED:
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      return {ErrorCode::kResourceExhausted, said + " (gave up retrying)"};
    default:
      return Error::internal(said);
  }
}

}  // namespace

WorkerClient::WorkerClient(WorkerClientOptions options) : options_(std::move(options)) {
  grpc::ChannelArguments arguments;
  arguments.SetMaxReceiveMessageSize(64 * 1024 * 1024);  // a lease with a large checkpoint
  std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::InsecureChannelCredentials();
  if (options_.tls_root_certificates) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = *options_.tls_root_certificates;
    credentials = grpc::SslCredentials(ssl);
  }
  channel_ = grpc::CreateCustomChannel(options_.server, credentials, arguments);
  stub_ = crush::v1::WorkerService::NewStub(channel_);
}

template <typename Response, typename Request, typename Method>
Result<Response> WorkerClient::call(const char* name, const Request& request, Method method) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point give_up =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(
                         std::chrono::duration<double>(options_.retry_seconds));
  std::chrono::duration<double> backoff(0.1);
  while (true) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() +
                         std::chrono::duration_cast<std::chrono::system_clock::duration>(
                             std::chrono::duration<double>(options_.call_seconds)));
    if (options_.token)
      context.AddMetadata("authorization", "Bearer " + *options_.token);
    Response response;
    const grpc::Status status = ((*stub_).*method)(&context, request, &response);
    if (status.ok())
      return response;
    if (!transient(status.error_code()) || Clock::now() + backoff > give_up)
      return from_grpc(status, options_.server, name);
    std::this_thread::sleep_for(backoff);
    backoff = std::min(backoff * 2.0, std::chrono::duration<double>(2.0));
  }
}

Result<crush::v1::LeaseJobResponse> WorkerClient::lease_job(
    const crush::v1::LeaseJobRequest& request) {
  return call<crush::v1::LeaseJobResponse>("LeaseJob", request,
                                           &crush::v1::WorkerService::Stub::LeaseJob);
}

Result<crush::v1::RenewLeaseResponse> WorkerClient::renew_lease(
    const crush::v1::RenewLeaseRequest& request) {
  return call<crush::v1::RenewLeaseResponse>("RenewLease", request,
                                             &crush::v1::WorkerService::Stub::RenewLease);
}

Result<crush::v1::ReportResponse> WorkerClient::report_progress(
    const crush::v1::ReportProgressRequest& request) {
  return call<crush::v1::ReportResponse>("ReportProgress", request,
                                         &crush::v1::WorkerService::Stub::ReportProgress);
}

Result<crush::v1::ReportResponse> WorkerClient::upload_checkpoint(
    const crush::v1::UploadCheckpointRequest& request) {
  return call<crush::v1::ReportResponse>("UploadCheckpoint", request,
                                         &crush::v1::WorkerService::Stub::UploadCheckpoint);
}

Result<crush::v1::ReportResponse> WorkerClient::report_result(
    const crush::v1::ReportResultRequest& request) {
  return call<crush::v1::ReportResponse>("ReportResult", request,
                                         &crush::v1::WorkerService::Stub::ReportResult);
}

}  // namespace crush::rpc
