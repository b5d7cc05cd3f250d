#include "http/metrics.h"

#include <cmath>
#include <functional>
#include <prometheus/metric_family.h>
#include <prometheus/text_serializer.h>
#include <utility>
#include <vector>

namespace crush::http {
namespace {

using prometheus::ClientMetric;
using prometheus::MetricFamily;
using prometheus::MetricType;

MetricFamily gauge(std::string name, std::string help, double value) {
  ClientMetric metric;
  metric.gauge.value = value;
  return {std::move(name), std::move(help), MetricType::Gauge, {metric}};
}

// One gauge family over the running jobs, labelled by study and job.
MetricFamily per_job(std::string name, std::string help,
                     const std::vector<jobs::RunningJobStatus>& running,
                     const std::function<double(const jobs::RunningJobStatus&)>& value) {
  MetricFamily family{std::move(name), std::move(help), MetricType::Gauge, {}};
  for (const jobs::RunningJobStatus& job : running) {
    ClientMetric metric;
    metric.label = {{"study", job.study_id}, {"job", job.job_id}};
    metric.gauge.value = value(job);
    family.metric.push_back(std::move(metric));
  }
  return family;
}

// A plate quantity of a sample: NaN (no plate yet) reads 0, as the API's absent field does.
double plate_value(double value) {
  return std::isnan(value) ? 0.0 : value;
}

}  // namespace

Result<std::string> metrics_text(jobs::JobService& service, storage::Store& store) {
  const jobs::ServiceStatus status = service.status();
  const std::vector<jobs::RunningJobStatus>& running = status.running;
  std::vector<MetricFamily> families;
  using Job = jobs::RunningJobStatus;
  families.push_back(per_job("crush_job_progress_ratio", "Progress of a running job, 0 to 1",
                             running, [](const Job& j) { return j.progress; }));
  families.push_back(per_job("crush_job_plate_force_newtons", "Force on the top plate, N", running,
                             [](const Job& j) { return plate_value(j.sample.plate_force); }));
  families.push_back(
      per_job("crush_job_plate_displacement_meters", "Displacement u_z of the top plate, m",
              running, [](const Job& j) { return plate_value(j.sample.plate_displacement); }));
  families.push_back(per_job("crush_job_fracture_area_square_meters",
                             "Fracture area A created so far, m^2", running,
                             [](const Job& j) { return j.sample.fracture_area; }));
  families.push_back(per_job("crush_job_fragments", "Grains in the simulation", running,
                             [](const Job& j) { return static_cast<double>(j.sample.fragments); }));
  families.push_back(per_job("crush_job_steps_per_second",
                             "Time steps per second of wall clock, over the last sample interval",
                             running, [](const Job& j) { return j.sample.steps_per_second; }));
  families.push_back(per_job("crush_job_solver_sweeps",
                             "Gauss-Seidel sweeps of the last step's contact solve", running,
                             [](const Job& j) { return static_cast<double>(j.sample.sweeps); }));
  families.push_back(per_job("crush_job_solver_residual",
                             "Normalised residual of the last step's contact solve", running,
                             [](const Job& j) { return j.sample.residual; }));
  families.push_back(gauge("crush_queue_length", "Jobs waiting for a worker", status.queued));

  MetricFamily by_state{"crush_jobs", "Jobs of every study by state", MetricType::Gauge, {}};
  Result<storage::JobCounts> counts = store.all_job_counts();
  if (!counts)
    return Error{counts.error().code,
                 "crush_jobs: the job counts cannot be read: " + counts.error().message};
  {
    const std::pair<const char*, int> states[] = {
        {"QUEUED", counts->queued},         {"RUNNING", counts->running},
        {"SUCCEEDED", counts->succeeded},   {"FAILED", counts->failed},
        {"CANCELLING", counts->cancelling}, {"CANCELLED", counts->cancelled}};
    for (const auto& [state, count] : states) {
      ClientMetric metric;
      metric.label = {{"state", state}};
      metric.gauge.value = count;
      by_state.metric.push_back(std::move(metric));
    }
  }
  families.push_back(std::move(by_state));

  const storage::StoreStats stats = store.stats();
  ClientMetric latency;
  latency.summary.sample_count = stats.writes_completed;
  latency.summary.sample_sum = stats.write_seconds;
  families.push_back({"crush_store_write_seconds",
                      "Store write latency from the call to its commit, s",
                      MetricType::Summary,
                      {latency}});
  ClientMetric transactions;
  transactions.counter.value = static_cast<double>(stats.transactions);
  families.push_back({"crush_store_transactions_total",
                      "Transactions committed by the store's writer (group commit)",
                      MetricType::Counter,
                      {transactions}});
  families.push_back(gauge("crush_watchers", "Event streams connected (gRPC watches and HTTP SSE)",
                           status.watchers));
  return prometheus::TextSerializer().Serialize(families);
}

}  // namespace crush::http
