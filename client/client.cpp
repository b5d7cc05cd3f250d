#include "client/client.h"

#include <algorithm>
#include <string_view>
#include <thread>
#include <utility>

namespace crush::client {

namespace v1 = crush::v1;

Client::Client(std::shared_ptr<grpc::ChannelInterface> channel, CallSettings settings)
    : stub_(v1::CrushService::NewStub(std::move(channel))), settings_(std::move(settings)) {}

void Client::add_token(grpc::ClientContext* context) const {
  if (!settings_.token.empty())
    context->AddMetadata("authorization", "Bearer " + settings_.token);
}

void Client::prepare_unary(grpc::ClientContext* context) const {
  add_token(context);
  context->set_deadline(std::chrono::system_clock::now() + settings_.timeout);
}

grpc::Status Client::create_study(const v1::CreateStudyRequest& request, v1::Study* study) {
  grpc::ClientContext context;
  prepare_unary(&context);
  return stub_->CreateStudy(&context, request, study);
}

grpc::Status Client::get_study(const std::string& name, v1::Study* study) {
  grpc::ClientContext context;
  prepare_unary(&context);
  v1::GetStudyRequest request;
  request.set_name(name);
  return stub_->GetStudy(&context, request, study);
}

grpc::Status Client::list_studies(v1::JobState state, int page_size,
                                  v1::ListStudiesResponse* studies) {
  studies->Clear();
  v1::ListStudiesRequest request;
  request.set_state_filter(state);
  request.set_page_size(page_size);
  do {
    grpc::ClientContext context;
    prepare_unary(&context);
    v1::ListStudiesResponse page;
    if (grpc::Status status = stub_->ListStudies(&context, request, &page); !status.ok())
      return status;
    for (v1::Study& study : *page.mutable_studies())
      *studies->add_studies() = std::move(study);
    request.set_page_token(page.next_page_token());
  } while (!request.page_token().empty());
  return grpc::Status::OK;
}

grpc::Status Client::cancel_study(const std::string& name, v1::Study* study) {
  grpc::ClientContext context;
  prepare_unary(&context);
  v1::CancelStudyRequest request;
  request.set_name(name);
  return stub_->CancelStudy(&context, request, study);
}

grpc::Status Client::delete_study(const std::string& name) {
  grpc::ClientContext context;
  prepare_unary(&context);
  v1::DeleteStudyRequest request;
  request.set_name(name);
  v1::DeleteStudyResponse response;
  return stub_->DeleteStudy(&context, request, &response);
}

grpc::Status Client::get_job(const std::string& name, v1::Job* job) {
  grpc::ClientContext context;
  prepare_unary(&context);
  v1::GetJobRequest request;
  request.set_name(name);
  return stub_->GetJob(&context, request, job);
}

grpc::Status Client::list_jobs(const std::string& study, v1::ListJobsResponse* jobs) {
  jobs->Clear();
  v1::ListJobsRequest request;
  request.set_parent(study);
  do {
    grpc::ClientContext context;
    prepare_unary(&context);
    v1::ListJobsResponse page;
    if (grpc::Status status = stub_->ListJobs(&context, request, &page); !status.ok())
      return status;
    for (v1::Job& job : *page.mutable_jobs())
      *jobs->add_jobs() = std::move(job);
    request.set_page_token(page.next_page_token());
  } while (!request.page_token().empty());
  return grpc::Status::OK;
}

grpc::Status Client::get_series(const std::string& job, v1::GetSeriesResponse* series) {
  series->Clear();
  v1::GetSeriesRequest request;
  request.set_job(job);
  do {
    grpc::ClientContext context;
    prepare_unary(&context);
    v1::GetSeriesResponse page;
    if (grpc::Status status = stub_->GetSeries(&context, request, &page); !status.ok())
      return status;
    for (v1::SeriesSample& sample : *page.mutable_samples())
      *series->add_samples() = std::move(sample);
    request.set_page_token(page.next_page_token());
  } while (!request.page_token().empty());
  return grpc::Status::OK;
}

grpc::Status Client::get_fragments(const std::string& job, v1::GetFragmentsResponse* fragments) {
  fragments->Clear();
  v1::GetFragmentsRequest request;
  request.set_job(job);
  do {
    grpc::ClientContext context;
    prepare_unary(&context);
    v1::GetFragmentsResponse page;
    if (grpc::Status status = stub_->GetFragments(&context, request, &page); !status.ok())
      return status;
    for (v1::Fragment& fragment : *page.mutable_fragments())
      *fragments->add_fragments() = std::move(fragment);
    request.set_page_token(page.next_page_token());
  } while (!request.page_token().empty());
  return grpc::Status::OK;
}

grpc::Status Client::get_distribution(const v1::GetDistributionRequest& request,
                                      v1::Distribution* distribution) {
  grpc::ClientContext context;
  prepare_unary(&context);
  return stub_->GetDistribution(&context, request, distribution);
}

grpc::Status Client::get_collapse(const v1::GetCollapseRequest& request, v1::Collapse* collapse) {
  grpc::ClientContext context;
  prepare_unary(&context);
  return stub_->GetCollapse(&context, request, collapse);
}

grpc::Status Client::get_anisotropy(const v1::GetNetworkRequest& request,
                                    v1::Anisotropy* anisotropy) {
  grpc::ClientContext context;
  prepare_unary(&context);
  return stub_->GetAnisotropy(&context, request, anisotropy);
}

grpc::Status Client::get_coordination(const v1::GetNetworkRequest& request,
                                      v1::Coordination* coordination) {
  grpc::ClientContext context;
  prepare_unary(&context);
  return stub_->GetCoordination(&context, request, coordination);
}

grpc::Status Client::watch(const std::string& name, const WatchSettings& settings,
                           const EventHandler& on_event) {
  const bool watch_job = classify_name(name) == NameKind::kJob;
  std::int64_t last_sequence = settings.after_sequence;
  bool seen_any = false;
  int reconnects = 0;
  std::chrono::milliseconds backoff = settings.first_backoff;
  for (;;) {
    grpc::ClientContext context;
    add_token(&context);
    std::unique_ptr<grpc::ClientReader<v1::Event>> reader;
    if (watch_job) {
      v1::WatchJobRequest request;
      request.set_name(name);
      request.set_after_sequence(last_sequence);
      reader = stub_->WatchJob(&context, request);
    } else {
      v1::WatchStudyRequest request;
      request.set_name(name);
      request.set_after_sequence(last_sequence);
      reader = stub_->WatchStudy(&context, request);
    }
    bool progressed = false;
    v1::Event event;
    while (reader->Read(&event)) {
      // Sequence numbers start at 1; one not above the last seen (or asked to skip) is a
      // replay after a reconnection.
      if ((seen_any || last_sequence > 0) && event.sequence() <= last_sequence)
        continue;
      seen_any = true;
      progressed = true;
      last_sequence = event.sequence();
      on_event(event);
    }
    grpc::Status status = reader->Finish();
    if (status.error_code() != grpc::StatusCode::UNAVAILABLE)
      return status;
    if (progressed) {
      reconnects = 0;
      backoff = settings.first_backoff;
    }
    if (reconnects >= settings.max_reconnects)
      return status;
    ++reconnects;
    std::this_thread::sleep_for(backoff);
    backoff = std::min(backoff * 2, settings.max_backoff);
  }
}

NameKind classify_name(const std::string& name) {
  // studies/S or studies/S/jobs/J with non-empty ids free of '/'.
  constexpr std::string_view kStudies = "studies/";
  constexpr std::string_view kJobs = "/jobs/";
  const std::string_view text = name;
  if (!text.starts_with(kStudies))
    return NameKind::kInvalid;
  const std::string_view rest = text.substr(kStudies.size());
  const std::size_t slash = rest.find('/');
  if (slash == 0 || rest.empty())
    return NameKind::kInvalid;
  if (slash == std::string_view::npos)
    return NameKind::kStudy;
  const std::string_view tail = rest.substr(slash);
  if (!tail.starts_with(kJobs))
    return NameKind::kInvalid;
  const std::string_view job = tail.substr(kJobs.size());
  if (job.empty() || job.find('/') != std::string_view::npos)
    return NameKind::kInvalid;
  return NameKind::kJob;
}

std::string study_of(const std::string& name) {
  const std::size_t jobs = name.find("/jobs/");
  return jobs == std::string::npos ? name : name.substr(0, jobs);
}

}  // namespace crush::client
