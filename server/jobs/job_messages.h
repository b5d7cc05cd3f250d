// The one mapping between a job's store rows (jobs/job_outputs.h, storage/store.h) and the API's
// messages: series samples and fragments as GetSeries, GetFragments and events show them, and a
// JobOutputs batch as a worker reports it (worker_service.proto's ReportProgress). crushd and
// `crushd work` both convert here, so a job's rows are the same wherever it ran.
#pragma once

#include "crush/v1/crush_service.pb.h"
#include "crush/v1/worker_service.pb.h"
#include "jobs/job_outputs.h"
#include "storage/store.h"

namespace crush::jobs {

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
