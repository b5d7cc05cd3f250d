// The one mapping between a job's store rows (jobs/job_outputs.h, storage/store.h) and the API's
// messages: series samples and fragments as GetSeries, GetFragments and events show them, and a
// JobOutputs batch as a worker reports it (worker_service.proto's ReportProgress). crushd and
// `crushd work` both convert here, so a job's rows are the same wherever it ran.
//
// It lives in jobs/ and not in api_convert/ because the job service writes events in the
// API's own format (a stored event is a serialized crush.v1.Event, docs/storage.md) and
// `crushd work` reports in it: it is the stored format's codec, and api_convert/ uses it for
// the same rows in replies. JobService's calls never take or give these messages.
#pragma once

#include "crush/v1/crush_service.pb.h"
#include "crush/v1/worker_service.pb.h"
#include "jobs/job_outputs.h"
#include "storage/store.h"

namespace crush::jobs {

// The API's name of a state ("SUCCEEDED"), as errors and logs spell it.
std::string state_name(storage::JobState state);

// A stored sample as the API shows it: NaN (no plate yet, no progress) is an absent field.
crush::v1::SeriesSample sample_message(const storage::SeriesRow& row);
storage::SeriesRow series_row_of(const crush::v1::SeriesSample& sample);

// A stored PSD snapshot as its event announces it (without the sizes).
crush::v1::PsdSnapshot psd_message(const storage::PsdRow& row);

crush::v1::Fragment fragment_message(const storage::FragmentRow& row);
storage::FragmentRow fragment_row_of(const crush::v1::Fragment& fragment);

// A batch as a report (lease id and sequence left for the caller), and back.
crush::v1::ReportProgressRequest progress_report(const JobOutputs& outputs);
JobOutputs outputs_of(const crush::v1::ReportProgressRequest& report);

}  // namespace crush::jobs
