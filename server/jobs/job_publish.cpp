// How anything of a job reaches the store and its watchers: persisted first, then announced.
#include <chrono>
#include <thread>

#include "jobs/job_messages.h"
#include "jobs/job_service.h"
#include "jobs/service_internal.h"

namespace crush::jobs {

using crush::v1::Event;
using namespace detail;

void JobService::notify(const std::string& study_id) {
  std::lock_guard lock(subscribers_mutex_);
  for (const auto& [id, subscriber] : subscribers_) {
    if (subscriber.first == study_id)
      subscriber.second();
  }
}

Status JobService::emit(const std::string& study_id, const std::string& job_id, Event event) {
  return emit_all(study_id, job_id, {std::move(event)});
}

Status JobService::emit_all(const std::string& study_id, const std::string& job_id,
                            std::vector<Event> events) {
  std::vector<storage::EventRow> rows;
  const std::int64_t now = now_ms();
  for (Event& event : events) {
    event.set_job("studies/" + study_id + "/jobs/" + job_id);
    event.set_time_unix_ms(now);
    storage::EventRow& row = rows.emplace_back();
    row.study_id = study_id;
    row.job_id = job_id;
    row.time_ms = now;
    row.kind = static_cast<int>(event.payload_case());
    row.payload = event.SerializeAsString();
  }
  {
    std::lock_guard lock(emit_mutex_);
    Result<std::vector<std::int64_t>> sequences = store_.append_events(std::move(rows));
    if (!sequences)
      return sequences.error();
  }
  notify(study_id);  // persisted first, then announced
  return Status::Ok();
}

std::optional<std::string> JobService::store_fault() const {
  std::lock_guard lock(fault_mutex_);
  return store_fault_;
}

bool JobService::persist(const RunningJob& running, bool final,
                         const std::function<Status()>& write) {
  for (bool waited = false;; waited = true) {
    const Status written = write();
    if (written) {
      if (waited) {
        std::lock_guard lock(fault_mutex_);
        if (store_fault_) {
          log_->info("the store writes again; paused jobs resume");
          store_fault_.reset();
        }
      }
      return true;
    }
    {
      std::lock_guard lock(fault_mutex_);
      if (!store_fault_) {
        log_->warn(
            "store write failed ({}); running jobs pause and retry every {} s, health is "
            "NOT_SERVING until it writes again",
            written.error().message, kStoreRetrySeconds);
      }
      store_fault_ = written.error().message;
    }
    // Wait, still answering a drain (and, for writes that are not final, a cancel) promptly.
    const auto until =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(kStoreRetrySeconds);
    while (std::chrono::steady_clock::now() < until) {
      if (running.stop_for_drain || (!final && running.cancel))
        return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
}

bool JobService::publish(RunningJob& running, storage::JobRow& job, const JobOutputs& outputs) {
  return publish_samples(running, job, outputs) && publish_snapshots(running, outputs);
}

// Series samples: persisted, then announced, then the job's row. What is already recorded is
// left out, so a report sent twice is recorded once.
bool JobService::publish_samples(RunningJob& running, storage::JobRow& job,
                                 const JobOutputs& outputs) {
  const std::string& study_id = running.study_id;
  const std::string& job_id = running.job_id;
  std::vector<storage::SeriesRow> rows;
  std::vector<int> fracture_counts;
  for (std::size_t i = 0; i < outputs.samples.size(); ++i) {
    if (outputs.samples[i].step <= running.recorded.last_sample_step)
      continue;
    rows.push_back(outputs.samples[i]);
    rows.back().study_id = study_id;
    rows.back().job_id = job_id;
    fracture_counts.push_back(outputs.fracture_counts[i]);
  }
  if (rows.empty())
    return true;
  if (!persist(running, false, [&] { return store_.append_series(rows); }))
    return false;
  // The batch's events in one append (all or nothing): a sample each, and a fracture count
  // where it changed. One store write per batch rather than per sample is what lets the
  // store keep up with many workers (docs/cluster.md).
  std::vector<Event> events;
  int fracture_count = running.recorded.fracture_count;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    *events.emplace_back().mutable_sample() = sample_message(rows[i]);
    if (fracture_counts[i] != fracture_count) {
      events.emplace_back().set_fracture_count(fracture_counts[i]);
      fracture_count = fracture_counts[i];
    }
  }
  if (!persist(running, false, [&] { return emit_all(study_id, job_id, events); }))
    return false;
  running.recorded.last_sample_step = rows.back().step;
  running.recorded.fracture_count = fracture_count;
  {
    std::lock_guard lock(running.latest_mutex);
    running.latest = rows.back();
    running.progress = outputs.progress;
  }
  if (running.cancel)  // a cancel has already written CANCELLING; do not undo it
    return true;
  job.step = outputs.step;
  job.sweep_cap_steps = outputs.sweep_cap_steps;
  job.progress = outputs.progress;
  job.update_time_ms = now_ms();
  return persist(running, false, [&] { return store_.update_job(job); });
}

// ParaView, PSD (persisted, then announced) and contact-network snapshots.
bool JobService::publish_snapshots(RunningJob& running, const JobOutputs& outputs) {
  const std::string& study_id = running.study_id;
  const std::string& job_id = running.job_id;
  if (outputs.vtk_snapshot) {
    storage::VtkSnapshotRow snapshot = *outputs.vtk_snapshot;
    snapshot.study_id = study_id;
    snapshot.job_id = job_id;
    if (!persist(running, false, [&] { return store_.save_vtk_snapshot(snapshot); }))
      return false;
  }
  for (storage::PsdRow psd : outputs.psds) {
    if (psd.index < running.recorded.psds)
      continue;
    psd.study_id = study_id;
    psd.job_id = job_id;
    if (!persist(running, false, [&] { return store_.save_psd(psd); }))
      return false;
    Event event;
    *event.mutable_psd() = psd_message(psd);
    if (!persist(running, false, [&] { return emit(study_id, job_id, event); }))
      return false;
    running.recorded.psds = psd.index + 1;
  }
  for (storage::NetworkRow network : outputs.networks) {
    network.study_id = study_id;
    network.job_id = job_id;
    if (!persist(running, false, [&] { return store_.save_network(network); }))
      return false;
  }
  return true;
}

}  // namespace crush::jobs
