#include "rpc/grpc_service.h"

#include <algorithm>
#include <atomic>
#include <fstream>
#include <spdlog/spdlog.h>
#include <sstream>
#include <type_traits>

#include <google/protobuf/stubs/logging.h>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>

#include "access/access.h"
#include "api_convert/api_convert.h"
#include "jobs/job_messages.h"

namespace crush::rpc {
namespace {

using crush::v1::CrushService;
namespace convert = crush::api_convert;

// protobuf reports a request that does not parse (a string field with invalid UTF-8) on
// stderr, one line per request, before the handler answers INVALID_ARGUMENT: any client could
// fill the server's log that way. Those lines go to the server's log at debug level; protobuf's
// other messages stay warnings.
void protobuf_log(google::protobuf::LogLevel level, const char* file, int line,
                  const std::string& message) {
  if (level >= google::protobuf::LOGLEVEL_FATAL)
    spdlog::critical("protobuf {}:{}: {}", file, line, message);
  else if (message.find("invalid UTF-8") != std::string::npos)
    spdlog::debug("protobuf: {}", message);
  else
    spdlog::warn("protobuf {}:{}: {}", file, line, message);
}

Result<std::string> read_file(const std::string& path, const char* what) {
  std::ifstream file(path);
  if (!file)
    return Error::invalid_argument(std::string(what) + ": cannot read " + path);
  std::ostringstream text;
  text << file.rdbuf();
  return text.str();
}

}  // namespace

grpc::Status to_grpc(const Error& error) {
  switch (error.code) {
    case ErrorCode::kInvalidArgument:
    case ErrorCode::kDegenerate:
      return {grpc::StatusCode::INVALID_ARGUMENT, error.message};
    case ErrorCode::kNotFound:
      return {grpc::StatusCode::NOT_FOUND, error.message};
    case ErrorCode::kFailedPrecondition:
      return {grpc::StatusCode::FAILED_PRECONDITION, error.message};
    case ErrorCode::kResourceExhausted:
      return {grpc::StatusCode::RESOURCE_EXHAUSTED, error.message};
    case ErrorCode::kInternal:
      return {grpc::StatusCode::INTERNAL, error.message};
  }
  return {grpc::StatusCode::UNKNOWN, error.message};
}

namespace {

// The bearer-token check of every call (none without a token).
grpc::Status authenticate(const std::optional<std::string>& token,
                          grpc::CallbackServerContext* context) {
  if (!token)
    return grpc::Status::OK;
  const auto& metadata = context->client_metadata();
  const auto it = metadata.find("authorization");
  std::optional<std::string_view> header;
  if (it != metadata.end())
    header = std::string_view(it->second.data(), it->second.size());
  if (std::optional<std::string> refusal = access::bearer_refusal(header, *token))
    return {grpc::StatusCode::UNAUTHENTICATED, *refusal};
  return grpc::Status::OK;
}

// Unary handlers: authenticate, parse, call, convert.
template <typename Request, typename Call>
grpc::ServerUnaryReactor* unary(const std::optional<std::string>& token,
                                grpc::CallbackServerContext* context,
                                const grpc::ByteBuffer* request_bytes,
                                grpc::ByteBuffer* response_bytes, Call&& call) {
  auto* reactor = context->DefaultReactor();
  if (grpc::Status denied = authenticate(token, context); !denied.ok()) {
    reactor->Finish(denied);
    return reactor;
  }
  Request request;
  grpc::ByteBuffer copy(*request_bytes);  // Deserialize consumes its buffer
  if (!grpc::SerializationTraits<Request>::Deserialize(&copy, &request).ok()) {
    reactor->Finish({grpc::StatusCode::INVALID_ARGUMENT,
                     "request: " + std::to_string(request_bytes->Length()) +
                         " bytes that do not parse as " + Request::descriptor()->full_name() +
                         " (" + Request::descriptor()->file()->name() + ")"});
    return reactor;
  }
  auto result = call(request);
  if (!result) {
    reactor->Finish(to_grpc(result.error()));
    return reactor;
  }
  bool own_buffer = false;
  reactor->Finish(grpc::SerializationTraits<std::decay_t<decltype(*result)>>::Serialize(
      *result, response_bytes, &own_buffer));
  return reactor;
}

}  // namespace

// The unary methods take their requests as bytes and parse them here: gRPC's typed callback
// handler answers a request that does not parse with UNIMPLEMENTED and no message (issue 11),
// which reads as "this server has no such method". The watches stay typed.
using ServiceBase = CrushService::WithRawCallbackMethod_CreateStudy<
    CrushService::WithRawCallbackMethod_GetStudy<CrushService::WithRawCallbackMethod_ListStudies<
        CrushService::WithRawCallbackMethod_CancelStudy<
            CrushService::WithRawCallbackMethod_DeleteStudy<
                CrushService::WithRawCallbackMethod_GetJob<
                    CrushService::WithRawCallbackMethod_ListJobs<
                        CrushService::WithRawCallbackMethod_GetSeries<
                            CrushService::WithRawCallbackMethod_GetDistribution<
                            CrushService::WithRawCallbackMethod_GetCollapse<
                                CrushService::WithRawCallbackMethod_GetFragments<
                                    CrushService::WithRawCallbackMethod_GetAnisotropy<
                                        CrushService::WithRawCallbackMethod_GetCoordination<
                                            CrushService::WithCallbackMethod_WatchStudy<
                                                CrushService::WithCallbackMethod_WatchJob<
                                                    CrushService::Service>>>>>>>>>>>>>>>;

class Server::Impl final : public ServiceBase {
 public:
  Impl(jobs::JobService& service, std::optional<std::string> token)
      : service_(service), token_(std::move(token)) {}

  template <typename Request, typename Call>
  grpc::ServerUnaryReactor* unary(grpc::CallbackServerContext* context,
                                  const grpc::ByteBuffer* request_bytes,
                                  grpc::ByteBuffer* response_bytes, Call&& call) {
    return rpc::unary<Request>(token_, context, request_bytes, response_bytes,
                               std::forward<Call>(call));
  }

  grpc::ServerUnaryReactor* CreateStudy(grpc::CallbackServerContext* c,
                                        const grpc::ByteBuffer* request,
                                        grpc::ByteBuffer* response) override {
    return unary<crush::v1::CreateStudyRequest>(c, request, response, [&](const auto& r) {
      return convert::converted(service_.create_study(convert::study_request(r)),
                                convert::study_message);
    });
  }
  grpc::ServerUnaryReactor* GetStudy(grpc::CallbackServerContext* c,
                                     const grpc::ByteBuffer* request,
                                     grpc::ByteBuffer* response) override {
    return unary<crush::v1::GetStudyRequest>(c, request, response, [&](const auto& r) {
      return convert::converted(service_.get_study(r.name()), convert::study_message);
    });
  }
  grpc::ServerUnaryReactor* ListStudies(grpc::CallbackServerContext* c,
                                        const grpc::ByteBuffer* request,
                                        grpc::ByteBuffer* response) override {
    return unary<crush::v1::ListStudiesRequest>(c, request, response, [&](const auto& r) {
      return convert::converted(service_.list_studies(convert::study_list_query(r)),
                                convert::study_page_message);
    });
  }
  grpc::ServerUnaryReactor* CancelStudy(grpc::CallbackServerContext* c,
                                        const grpc::ByteBuffer* request,
                                        grpc::ByteBuffer* response) override {
    return unary<crush::v1::CancelStudyRequest>(c, request, response, [&](const auto& r) {
      return convert::converted(service_.cancel_study(r.name()), convert::study_message);
    });
  }
  grpc::ServerUnaryReactor* DeleteStudy(grpc::CallbackServerContext* c,
                                        const grpc::ByteBuffer* request,
                                        grpc::ByteBuffer* response) override {
    return unary<crush::v1::DeleteStudyRequest>(
        c, request, response, [&](const auto& r) -> Result<crush::v1::DeleteStudyResponse> {
          if (Status s = service_.delete_study(r.name()); !s)
            return s.error();
          return crush::v1::DeleteStudyResponse{};
        });
  }
  grpc::ServerUnaryReactor* GetJob(grpc::CallbackServerContext* c, const grpc::ByteBuffer* request,
                                   grpc::ByteBuffer* response) override {
    return unary<crush::v1::GetJobRequest>(c, request, response, [&](const auto& r) {
      return convert::converted(service_.get_job(r.name()), convert::job_message);
    });
  }
  grpc::ServerUnaryReactor* ListJobs(grpc::CallbackServerContext* c,
                                     const grpc::ByteBuffer* request,
                                     grpc::ByteBuffer* response) override {
    return unary<crush::v1::ListJobsRequest>(c, request, response, [&](const auto& r) {
      return convert::converted(service_.list_jobs(convert::job_list_query(r)),
                                convert::job_list_message);
    });
  }
  grpc::ServerUnaryReactor* GetSeries(grpc::CallbackServerContext* c,
                                      const grpc::ByteBuffer* request,
                                      grpc::ByteBuffer* response) override {
    return unary<crush::v1::GetSeriesRequest>(c, request, response, [&](const auto& r) {
      return convert::converted(service_.get_series(convert::series_query(r)),
                                convert::series_page_message);
    });
  }
  grpc::ServerUnaryReactor* GetDistribution(grpc::CallbackServerContext* c,
                                            const grpc::ByteBuffer* request,
                                            grpc::ByteBuffer* response) override {
    return unary<crush::v1::GetDistributionRequest>(c, request, response, [&](const auto& r) {
      return convert::converted(service_.get_distribution(convert::distribution_query(r)),
                                convert::distribution_message);
    });
  }
  grpc::ServerUnaryReactor* GetCollapse(grpc::CallbackServerContext* c,
                                        const grpc::ByteBuffer* request,
                                        grpc::ByteBuffer* response) override {
    return unary<crush::v1::GetCollapseRequest>(c, request, response, [&](const auto& r) {
      return convert::converted(service_.get_collapse(convert::collapse_query(r)),
                                convert::collapse_message);
    });
  }
  grpc::ServerUnaryReactor* GetFragments(grpc::CallbackServerContext* c,
                                         const grpc::ByteBuffer* request,
                                         grpc::ByteBuffer* response) override {
    return unary<crush::v1::GetFragmentsRequest>(c, request, response, [&](const auto& r) {
      return convert::converted(service_.get_fragments(convert::fragment_query(r)),
                                convert::fragment_page_message);
    });
  }
  grpc::ServerUnaryReactor* GetAnisotropy(grpc::CallbackServerContext* c,
                                          const grpc::ByteBuffer* request,
                                          grpc::ByteBuffer* response) override {
    return unary<crush::v1::GetNetworkRequest>(c, request, response, [&](const auto& r) {
      return convert::converted(service_.get_anisotropy(convert::network_query(r)),
                                convert::anisotropy_message);
    });
  }
  grpc::ServerUnaryReactor* GetCoordination(grpc::CallbackServerContext* c,
                                            const grpc::ByteBuffer* request,
                                            grpc::ByteBuffer* response) override {
    return unary<crush::v1::GetNetworkRequest>(c, request, response, [&](const auto& r) {
      return convert::converted(service_.get_coordination(convert::network_query(r)),
                                convert::coordination_message);
    });
  }

  grpc::ServerWriteReactor<crush::v1::Event>* WatchStudy(
      grpc::CallbackServerContext* c, const crush::v1::WatchStudyRequest* request) override {
    return watch(c, request->name(), request->after_sequence());
  }
  grpc::ServerWriteReactor<crush::v1::Event>* WatchJob(
      grpc::CallbackServerContext* c, const crush::v1::WatchJobRequest* request) override {
    return watch(c, request->name(), request->after_sequence());
  }

 private:
  grpc::Status authenticate(grpc::CallbackServerContext* context) const {
    return rpc::authenticate(token_, context);
  }

  // One write in flight; the next event is read from the store after each write completes, or
  // when the job service announces new events. Ends when the target is finished and all its
  // events were sent, when the client cancels, or when the server shuts down.
  class WatchReactor final : public grpc::ServerWriteReactor<crush::v1::Event> {
   public:
    WatchReactor(jobs::JobService& service, jobs::JobService::WatchTarget target,
                 std::int64_t after)
        : service_(service), target_(std::move(target)), last_sent_(after) {
      subscription_ = service_.subscribe(target_.study_id, [this] { nudge(); });
      nudge();
    }

    void OnWriteDone(bool ok) override {
      std::lock_guard lock(mutex_);
      writing_ = false;
      if (!ok) {
        finish_locked(grpc::Status::CANCELLED);
        return;
      }
      pump_locked();
    }
    void OnCancel() override {
      std::lock_guard lock(mutex_);
      finish_locked(grpc::Status::CANCELLED);
    }
    void OnDone() override {
      service_.unsubscribe(subscription_);
      delete this;
    }

   private:
    void nudge() {
      std::lock_guard lock(mutex_);
      pump_locked();
    }
    void pump_locked() {
      if (writing_ || finished_)
        return;
      const bool done_before_read = service_.finished(target_);
      Result<std::vector<storage::EventRow>> rows = service_.events_after(target_, last_sent_, 1);
      Result<std::vector<crush::v1::Event>> events =
          rows ? convert::events(*rows) : Result<std::vector<crush::v1::Event>>(rows.error());
      if (!events) {
        finish_locked(to_grpc(events.error()));
        return;
      }
      if (events->empty()) {
        if (done_before_read || service_.draining()) {
          finish_locked(service_.draining() && !done_before_read
                            ? grpc::Status(grpc::StatusCode::UNAVAILABLE,
                                           "server is shutting down; reconnect from sequence " +
                                               std::to_string(last_sent_))
                            : grpc::Status::OK);
        }
        return;  // wait for a nudge
      }
      current_ = std::move(events->front());
      last_sent_ = current_.sequence();
      writing_ = true;
      StartWrite(&current_);
    }
    void finish_locked(const grpc::Status& status) {
      if (finished_)
        return;
      finished_ = true;
      Finish(status);
    }

    jobs::JobService& service_;
    jobs::JobService::WatchTarget target_;
    std::mutex mutex_;
    std::int64_t last_sent_;
    crush::v1::Event current_;
    bool writing_ = false;
    bool finished_ = false;
    std::uint64_t subscription_ = 0;
  };

  grpc::ServerWriteReactor<crush::v1::Event>* watch(grpc::CallbackServerContext* context,
                                                    const std::string& name, std::int64_t after) {
    class Refused final : public grpc::ServerWriteReactor<crush::v1::Event> {
     public:
      explicit Refused(const grpc::Status& status) { Finish(status); }
      void OnDone() override { delete this; }
    };
    if (grpc::Status denied = authenticate(context); !denied.ok())
      return new Refused(denied);
    if (after < 0) {
      return new Refused({grpc::StatusCode::INVALID_ARGUMENT, "after_sequence: must be >= 0"});
    }
    Result<jobs::JobService::WatchTarget> target = service_.watch_target(name);
    if (!target)
      return new Refused(to_grpc(target.error()));
    return new WatchReactor(service_, *target, after);
  }

  jobs::JobService& service_;
  std::optional<std::string> token_;
};

// The worker protocol's reports as the job service's types and back (only rpc/ speaks it;
// LeaseJob is converted in api_convert/ with the client API).
template <typename Response>
Result<Response> worker_answer(const Result<jobs::JobService::WorkerAnswer>& answer) {
  if (!answer)
    return answer.error();
  Response response;
  response.set_cancel(answer->cancel);
  return response;
}

Result<jobs::JobService::WorkerResult> worker_result(const crush::v1::ReportResultRequest& r) {
  if (r.state() != crush::v1::SUCCEEDED && r.state() != crush::v1::FAILED &&
      r.state() != crush::v1::CANCELLED && r.state() != crush::v1::QUEUED) {
    return Error::invalid_argument(
        "state: must be SUCCEEDED, FAILED, CANCELLED or QUEUED (given back), got " +
        crush::v1::JobState_Name(r.state()));
  }
  jobs::JobService::WorkerResult result;
  result.state = static_cast<storage::JobState>(r.state());  // the same numbers (store.h)
  result.error = r.error();
  result.stop_reason = r.stop_reason();
  result.step = r.step();
  result.sweep_cap_steps = r.sweep_cap_steps();
  result.warnings.assign(r.warnings().begin(), r.warnings().end());
  for (const crush::v1::Fragment& f : r.fragments())
    result.fragments.push_back(jobs::fragment_row_of(f));
  return result;
}

// The worker protocol (worker_service.proto): the same token, raw requests for the same reason.
using WorkerBase = crush::v1::WorkerService::WithRawCallbackMethod_LeaseJob<
    crush::v1::WorkerService::WithRawCallbackMethod_RenewLease<
        crush::v1::WorkerService::WithRawCallbackMethod_ReportProgress<
            crush::v1::WorkerService::WithRawCallbackMethod_UploadCheckpoint<
                crush::v1::WorkerService::WithRawCallbackMethod_ReportResult<
                    crush::v1::WorkerService::Service>>>>>;

class Server::WorkerImpl final : public WorkerBase {
 public:
  WorkerImpl(jobs::JobService& service, std::optional<std::string> token)
      : service_(service), token_(std::move(token)) {}

  grpc::ServerUnaryReactor* LeaseJob(grpc::CallbackServerContext* c,
                                     const grpc::ByteBuffer* request,
                                     grpc::ByteBuffer* response) override {
    return unary<crush::v1::LeaseJobRequest>(token_, c, request, response, [&](const auto& r) {
      return convert::converted(service_.lease_job(convert::lease_request(r)),
                                convert::lease_message);
    });
  }
  grpc::ServerUnaryReactor* RenewLease(grpc::CallbackServerContext* c,
                                       const grpc::ByteBuffer* request,
                                       grpc::ByteBuffer* response) override {
    return unary<crush::v1::RenewLeaseRequest>(token_, c, request, response, [&](const auto& r) {
      return worker_answer<crush::v1::RenewLeaseResponse>(service_.renew_lease(r.lease_id()));
    });
  }
  grpc::ServerUnaryReactor* ReportProgress(grpc::CallbackServerContext* c,
                                           const grpc::ByteBuffer* request,
                                           grpc::ByteBuffer* response) override {
    return unary<crush::v1::ReportProgressRequest>(
        token_, c, request, response, [&](const auto& r) {
          return worker_answer<crush::v1::ReportResponse>(
              service_.report_progress(r.lease_id(), r.sequence(), jobs::outputs_of(r)));
        });
  }
  grpc::ServerUnaryReactor* UploadCheckpoint(grpc::CallbackServerContext* c,
                                             const grpc::ByteBuffer* request,
                                             grpc::ByteBuffer* response) override {
    return unary<crush::v1::UploadCheckpointRequest>(
        token_, c, request, response, [&](const auto& r) {
          return worker_answer<crush::v1::ReportResponse>(service_.upload_checkpoint(
              r.lease_id(), r.sequence(), r.step(),
              std::vector<std::uint8_t>(r.checkpoint().begin(), r.checkpoint().end())));
        });
  }
  grpc::ServerUnaryReactor* ReportResult(grpc::CallbackServerContext* c,
                                         const grpc::ByteBuffer* request,
                                         grpc::ByteBuffer* response) override {
    return unary<crush::v1::ReportResultRequest>(
        token_, c, request, response, [&](const auto& r) -> Result<crush::v1::ReportResponse> {
          Result<jobs::JobService::WorkerResult> result = worker_result(r);
          if (!result)
            return result.error();
          return worker_answer<crush::v1::ReportResponse>(
              service_.report_result(r.lease_id(), r.sequence(), *result));
        });
  }

 private:
  jobs::JobService& service_;
  std::optional<std::string> token_;
};

Result<std::unique_ptr<Server>> Server::start(jobs::JobService& service,
                                              const ServerOptions& options) {
  google::protobuf::SetLogHandler(&protobuf_log);  // once, before any request is parsed
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  std::optional<std::string> token;
  if (options.bearer_token) {
    token = access::normalized_token(*options.bearer_token);
    if (!token) {
      return Error::invalid_argument(
          "token: must be printable ASCII without spaces, at least one character (the token "
          "is not shown)");
    }
  }
  const bool tls = options.tls_certificate_file || options.tls_key_file;
  if (!access::is_loopback_address(options.listen_address) && !(tls && token) &&
      !options.insecure) {
    return Error{ErrorCode::kFailedPrecondition,
                 "listen: " + options.listen_address +
                     " is not a loopback address; serving it needs TLS (--tls-cert, --tls-key) "
                     "and a token (--token-file), or --insecure to accept the risk"};
  }
  std::unique_ptr<Server> server(new Server());
  server->impl_ = std::make_unique<Impl>(service, token);
  server->worker_impl_ = std::make_unique<WorkerImpl>(service, token);
  std::shared_ptr<grpc::ServerCredentials> credentials = grpc::InsecureServerCredentials();
  if (options.tls_certificate_file || options.tls_key_file) {
    if (!options.tls_certificate_file || !options.tls_key_file) {
      return Error::invalid_argument("tls: both --tls-cert and --tls-key are required");
    }
    Result<std::string> certificate = read_file(*options.tls_certificate_file, "--tls-cert");
    if (!certificate)
      return certificate.error();
    Result<std::string> key = read_file(*options.tls_key_file, "--tls-key");
    if (!key)
      return key.error();
    grpc::SslServerCredentialsOptions ssl;
    ssl.pem_key_cert_pairs.push_back({*key, *certificate});
    credentials = grpc::SslServerCredentials(ssl);
  }
  grpc::ServerBuilder builder;
  builder.AddListeningPort(options.listen_address, credentials, &server->port_);
  builder.RegisterService(server->impl_.get());
  builder.RegisterService(server->worker_impl_.get());
  // A checkpoint upload of a large bed exceeds gRPC's default 4 MiB.
  builder.SetMaxReceiveMessageSize(kMaxReceiveBytes);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, options.keepalive_time_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, options.keepalive_timeout_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 5000);
  builder.SetMaxSendMessageSize(4 * 1024 * 1024);
  server->server_ = builder.BuildAndStart();
  if (!server->server_ || server->port_ == 0) {
    return Error::invalid_argument("listen: cannot bind " + options.listen_address);
  }
  server->server_->GetHealthCheckService()->SetServingStatus(true);
  server->health_thread_ = std::thread([raw = server.get(), &service] {
    bool serving = true;
    std::unique_lock lock(raw->health_mutex_);
    while (!raw->health_wake_.wait_for(lock, std::chrono::milliseconds(100),
                                       [raw] { return raw->health_stop_; })) {
      const bool writable = !service.store_fault().has_value();
      if (writable != serving) {
        serving = writable;
        raw->server_->GetHealthCheckService()->SetServingStatus(serving);
      }
    }
  });
  return server;
}

void Server::shutdown() {
  if (!server_)
    return;
  {
    std::lock_guard lock(health_mutex_);
    health_stop_ = true;
  }
  health_wake_.notify_all();
  if (health_thread_.joinable())
    health_thread_.join();
  server_->GetHealthCheckService()->SetServingStatus(false);
  server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(5));
}

void Server::wait() {
  if (server_)
    server_->Wait();
}

Server::~Server() {
  shutdown();
}

}  // namespace crush::rpc
