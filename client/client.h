// Client: the calls of crush.v1.CrushService as the CLI uses them. Every unary call carries the
// bearer token and the timeout; paged calls follow next_page_token and return one response
// holding every page (next_page_token empty); watch() follows an event stream to its end and
// resumes it after a broken connection from the last sequence number seen.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include <grpcpp/channel.h>
#include <grpcpp/client_context.h>
#include <grpcpp/support/status.h>

#include "crush/v1/crush_service.grpc.pb.h"

namespace crush::client {

struct CallSettings {
  std::string token;  // sent as `authorization: Bearer TOKEN`; empty: not sent
  std::chrono::milliseconds timeout{30000};  // deadline of each unary call (each page)
};

struct WatchSettings {
  std::int64_t after_sequence = 0;  // 0: from the first event
  // Reconnections after UNAVAILABLE without an event received in between; then the
  // UNAVAILABLE status is returned.
  int max_reconnects = 5;
  std::chrono::milliseconds first_backoff{500};  // doubled after each failed reconnection
  std::chrono::milliseconds max_backoff{8000};
};

class Client {
 public:
  using EventHandler = std::function<void(const crush::v1::Event&)>;

  Client(std::shared_ptr<grpc::ChannelInterface> channel, CallSettings settings);

  grpc::Status create_study(const crush::v1::CreateStudyRequest& request, crush::v1::Study* study);
  grpc::Status get_study(const std::string& name, crush::v1::Study* study);
  // Every study in the state (JOB_STATE_UNSPECIFIED: all), fetched page_size at a time
  // (0: the server's default).
  grpc::Status list_studies(crush::v1::JobState state, int page_size,
                            crush::v1::ListStudiesResponse* studies);
  grpc::Status cancel_study(const std::string& name, crush::v1::Study* study);
  grpc::Status delete_study(const std::string& name);
  grpc::Status get_job(const std::string& name, crush::v1::Job* job);
  grpc::Status list_jobs(const std::string& study, crush::v1::ListJobsResponse* jobs);
  grpc::Status get_series(const std::string& job, crush::v1::GetSeriesResponse* series);
  grpc::Status get_fragments(const std::string& job, crush::v1::GetFragmentsResponse* fragments);
  grpc::Status get_distribution(const crush::v1::GetDistributionRequest& request,
                                crush::v1::Distribution* distribution);
  grpc::Status get_collapse(const crush::v1::GetCollapseRequest& request,
                            crush::v1::Collapse* collapse);
  grpc::Status get_anisotropy(const crush::v1::GetNetworkRequest& request,
                              crush::v1::Anisotropy* anisotropy);
  grpc::Status get_coordination(const crush::v1::GetNetworkRequest& request,
                                crush::v1::Coordination* coordination);

  // WatchStudy for studies/S, WatchJob for studies/S/jobs/J. Calls on_event for every event
  // in sequence order (never twice for one sequence number, across reconnections) and returns
  // the status that ended the stream: OK when the study or job is done.
  grpc::Status watch(const std::string& name, const WatchSettings& settings,
                     const EventHandler& on_event);

 private:
  void prepare_unary(grpc::ClientContext* context) const;
  void add_token(grpc::ClientContext* context) const;

  std::unique_ptr<crush::v1::CrushService::Stub> stub_;
  CallSettings settings_;
};

// studies/S -> kStudy, studies/S/jobs/J -> kJob; anything else kInvalid.
enum class NameKind { kInvalid, kStudy, kJob };
NameKind classify_name(const std::string& name);

// The study of a study or job name: studies/S/jobs/J -> studies/S.
std::string study_of(const std::string& name);

}  // namespace crush::client
