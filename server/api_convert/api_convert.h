// The API's protobuf messages (crush_service.proto, worker_service.proto) as JobService's types
// and back: the one place they are converted, used by the gRPC handlers (rpc/) and the HTTP
// gateway (http/), so a JSON reply is the gRPC reply printed. After the engine-transport split
// of Arrow Flight: the job service speaks store and engine types (jobs/service_types.h), and a
// handler checks the caller, converts the request, calls the service and converts the answer.
//
// Requests are converted as given: checking their fields is the service's, and its error
// messages name the fields as the API spells them. A listing query carries the encoded size of
// its items (service_types.h, "Paging"), measured here as the message each item becomes.
//
// Stored events are serialized crush.v1.Event (jobs/job_messages.h writes them); events() reads
// them back with their sequence numbers. The series, fragment and PSD rows are converted by
// jobs/job_messages.h, the stored format's codec, so a row reads the same in a reply and in an
// event.
#pragma once

#include <optional>
#include <vector>

#include "crush/common/result.h"
#include "crush/v1/crush_service.pb.h"
#include "crush/v1/worker_service.pb.h"
#include "jobs/service_types.h"

namespace crush::api_convert {

// Requests.
jobs::StudyRequest study_request(const crush::v1::CreateStudyRequest& request);
jobs::StudyListQuery study_list_query(const crush::v1::ListStudiesRequest& request);
jobs::JobListQuery job_list_query(const crush::v1::ListJobsRequest& request);
jobs::SeriesQuery series_query(const crush::v1::GetSeriesRequest& request);
jobs::FragmentQuery fragment_query(const crush::v1::GetFragmentsRequest& request);
jobs::DistributionQuery distribution_query(const crush::v1::GetDistributionRequest& request);
jobs::CollapseQuery collapse_query(const crush::v1::GetCollapseRequest& request);
jobs::NetworkQuery network_query(const crush::v1::GetNetworkRequest& request);
jobs::LeaseRequest lease_request(const crush::v1::LeaseJobRequest& request);

// Answers.
crush::v1::Study study_message(const jobs::StudyInfo& study);
crush::v1::ListStudiesResponse study_page_message(const jobs::StudyPage& page);
crush::v1::Job job_message(const jobs::JobInfo& job);
crush::v1::ListJobsResponse job_list_message(const jobs::JobList& list);
crush::v1::GetSeriesResponse series_page_message(const jobs::SeriesPage& page);
crush::v1::GetFragmentsResponse fragment_page_message(const jobs::FragmentPage& page);
crush::v1::Distribution distribution_message(const jobs::DistributionAnswer& answer);
crush::v1::Collapse collapse_message(const jobs::CollapseAnswer& answer);
crush::v1::Anisotropy anisotropy_message(const jobs::NetworkAnswer& answer);
crush::v1::Coordination coordination_message(const jobs::NetworkAnswer& answer);
// nullopt: no job is queued now (an empty lease id).
crush::v1::LeaseJobResponse lease_message(const std::optional<jobs::LeaseGrant>& grant);

// Stored events as the watches send them; kInternal when one does not parse.
Result<std::vector<crush::v1::Event>> events(const std::vector<storage::EventRow>& rows);

// A service answer converted, or its error passed on.
template <typename T, typename Convert>
auto converted(const Result<T>& answer, Convert convert) -> Result<decltype(convert(*answer))> {
  if (!answer)
    return answer.error();
  return convert(*answer);
}

}  // namespace crush::api_convert
