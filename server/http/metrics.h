// crushd's Prometheus metrics (GET /metrics), all prefixed crush_. They are read at scrape time
// from the job service and the store, so nothing is updated on the simulation's path and a
// scrape costs one count query:
//   per running job (labels study, job): progress, plate force and displacement, fracture area,
//     fragments, steps/s, sweeps and residual of its last series sample;
//   crush_queue_length, crush_jobs{state} over every study;
//   crush_store_write_seconds (summary: count and sum of the store's write latency as callers
//     see it), crush_store_transactions_total, crush_watchers (gRPC and HTTP event streams).
// prometheus-cpp's text serializer writes the exposition format.
#pragma once

#include <string>

#include "jobs/job_service.h"
#include "storage/store.h"

namespace crush::http {

// The exposition text (text/plain; version=0.0.4). An error naming the count when the store
// cannot answer: a scrape fails rather than reading as no jobs.
Result<std::string> metrics_text(jobs::JobService& service, storage::Store& store);

}  // namespace crush::http
