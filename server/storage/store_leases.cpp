// Store: job leases (store.h, JobLease).
#include "storage/row_codec.h"
#include "storage/store.h"
#include "storage/store_queries.h"
#include "storage/write_queue.h"

namespace crush::storage {

using namespace detail;
using sql::Connection;
using sql::Statement;

// --- Leases ---

namespace {

Error lease_lost(const std::string& study_id, const std::string& job_id,
                 const std::string& lease_id) {
  return Error{ErrorCode::kFailedPrecondition, "lease lost: " + job_name(study_id, job_id) +
                                                   " no longer holds lease '" + lease_id +
                                                   "' (it expired or the job was leased again)"};
}

}  // namespace

Result<JobLease> Store::claim_job(JobLease lease, int64_t now) {
  if (lease.lease_id.empty()) {
    return invalid("lease id is empty");
  }
  Status s = impl_->write([&](Connection& c) -> Status {
    Result<Statement> q = c.prepare(std::string("SELECT ") + kLeaseColumns +
                                    ", j.state FROM jobs j WHERE j.study_id = ?1 AND j.id = ?2");
    if (!q.ok()) {
      return q.error();
    }
    q->bind_text(1, lease.study_id).bind_text(2, lease.job_id);
    Result<bool> row = q->step();
    if (!row.ok()) {
      return row.error();
    }
    if (!*row) {
      return not_found(job_name(lease.study_id, lease.job_id) + " not found");
    }
    const JobLease held = read_lease(*q);
    const auto state = static_cast<JobState>(q->integer(7));
    if (state == JobState::kSucceeded || state == JobState::kFailed ||
        state == JobState::kCancelled) {
      return Error{ErrorCode::kFailedPrecondition,
                   job_name(lease.study_id, lease.job_id) + " is finished; it is not leased"};
    }
    const bool retried = held.lease_id == lease.lease_id;
    if (!held.lease_id.empty() && !retried && held.expiry_ms >= now) {
      return Error{ErrorCode::kFailedPrecondition,
                   job_name(lease.study_id, lease.job_id) + " is leased to " + held.holder +
                       " until Unix ms " + std::to_string(held.expiry_ms)};
    }
    Result<Statement> upd = c.prepare(
        "UPDATE jobs SET lease_id = ?3, lease_holder = ?4, lease_remote = ?5, "
        "lease_expiry_ms = ?6, lease_count = lease_count + ?7 WHERE study_id = ?1 AND id = ?2");
    if (!upd.ok()) {
      return upd.error();
    }
    upd->bind_text(1, lease.study_id)
        .bind_text(2, lease.job_id)
        .bind_text(3, lease.lease_id)
        .bind_text(4, lease.holder)
        .bind_int(5, lease.remote ? 1 : 0)
        .bind_int(6, lease.expiry_ms)
        .bind_int(7, retried ? 0 : 1);
    if (Status r = upd->run(); !r) {
      return r;
    }
    lease.count = held.count + (retried ? 0 : 1);
    return Status::Ok();
  });
  if (!s) {
    return s.error();
  }
  return lease;
}

Status Store::renew_lease(const std::string& study_id, const std::string& job_id,
                          const std::string& lease_id, int64_t expiry_ms, int64_t now) {
  return impl_->write([&](Connection& c) -> Status {
    Result<Statement> upd = c.prepare(
        "UPDATE jobs SET lease_expiry_ms = max(lease_expiry_ms, ?4) WHERE study_id = ?1 AND "
        "id = ?2 AND lease_id = ?3 AND lease_id != '' AND lease_expiry_ms >= ?5");
    if (!upd.ok()) {
      return upd.error();
    }
    upd->bind_text(1, study_id).bind_text(2, job_id).bind_text(3, lease_id).bind_int(4, expiry_ms);
    upd->bind_int(5, now);
    if (Status r = upd->run(); !r) {
      return r;
    }
    if (upd->changes() == 0) {
      if (Status exists = require_job(c, study_id, job_id); !exists) {
        return exists;
      }
      return lease_lost(study_id, job_id, lease_id);
    }
    return Status::Ok();
  });
}

Status Store::release_lease(const std::string& study_id, const std::string& job_id,
                            const std::string& lease_id) {
  return impl_->write([&](Connection& c) -> Status {
    Result<Statement> upd = c.prepare(
        "UPDATE jobs SET lease_id = '', lease_holder = '', lease_remote = 0, lease_expiry_ms = 0 "
        "WHERE study_id = ?1 AND id = ?2 AND lease_id = ?3");
    if (!upd.ok()) {
      return upd.error();
    }
    upd->bind_text(1, study_id).bind_text(2, job_id).bind_text(3, lease_id);
    return upd->run();
  });
}

Result<std::vector<JobLease>> Store::leases() {
  const std::string sql = std::string("SELECT ") + kLeaseColumns +
                          " FROM jobs j JOIN studies s ON s.id = j.study_id WHERE j.lease_id != "
                          "'' ORDER BY s.create_time_ms, s.id, j.ordinal";
  return impl_->read<std::vector<JobLease>>([&](Connection& c) {
    return collect<JobLease>(
        c, sql, [](Statement&) {}, read_lease);
  });
}

Status Store::release_local_leases() {
  return impl_->write([](Connection& c) -> Status {
    return c.exec(
        "UPDATE jobs SET lease_id = '', lease_holder = '', lease_expiry_ms = 0 "
        "WHERE lease_id != '' AND lease_remote = 0");
  });
}

}  // namespace crush::storage
