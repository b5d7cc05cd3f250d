// Store: the per-study event log.
#include "storage/row_codec.h"
#include "storage/store.h"
#include "storage/store_queries.h"
#include "storage/write_queue.h"

namespace crush::storage {

using namespace detail;
using sql::Connection;
using sql::Statement;

// --- Events ---

Result<std::vector<int64_t>> Store::append_events(std::vector<EventRow> events) {
  const int64_t now = now_ms();
  for (EventRow& e : events) {
    if (e.study_id.empty()) {
      return invalid("an event has an empty study id");
    }
    if (e.time_ms == 0) {
      e.time_ms = now;
    }
  }
  if (events.empty()) {
    return std::vector<int64_t>();
  }
  std::vector<int64_t> sequences;
  Status s = impl_->write([&](Connection& c) -> Status {
    sequences.clear();
    Result<Statement> next = c.prepare(
        "UPDATE studies SET last_sequence = last_sequence + 1 WHERE id = ?1 "
        "RETURNING last_sequence");
    Result<Statement> ins = c.prepare(
        "INSERT INTO events (study_id, sequence, job_id, time_ms, kind, payload) "
        "VALUES (?1, ?2, ?3, ?4, ?5, ?6)");
    if (!next.ok()) {
      return next.error();
    }
    if (!ins.ok()) {
      return ins.error();
    }
    for (const EventRow& e : events) {
      next->bind_text(1, e.study_id);
      Result<bool> row = next->step();
      if (!row.ok()) {
        return row.error();
      }
      if (!*row) {
        return not_found("study '" + e.study_id + "' not found");
      }
      const int64_t sequence = next->integer(0);
      if (Status r = next->run(); !r) {  // finish the RETURNING statement
        return r;
      }
      ins->bind_text(1, e.study_id)
          .bind_int(2, sequence)
          .bind_text(3, e.job_id)
          .bind_int(4, e.time_ms)
          .bind_int(5, e.kind)
          .bind_blob(6, e.payload);
      if (Status r = ins->run(); !r) {
        return r;
      }
      sequences.push_back(sequence);
    }
    return Status::Ok();
  });
  if (!s) {
    return s.error();
  }
  return sequences;
}

Result<std::vector<EventRow>> Store::events_after(const std::string& study_id,
                                                  int64_t after_sequence, int limit) {
  if (Status s = check_limit(limit, "limit"); !s) {
    return s.error();
  }
  return impl_->read<std::vector<EventRow>>([&](Connection& c) {
    return or_missing_study(
        c,
        collect<EventRow>(
            c,
            std::string("SELECT ") + kEventColumns +
                " FROM events WHERE study_id = ?1 AND sequence > ?2 ORDER BY sequence LIMIT ?3",
            [&](Statement& s) {
              s.bind_text(1, study_id).bind_int(2, after_sequence).bind_int(3, limit);
            },
            read_event),
        study_id);
  });
}

Result<std::vector<EventRow>> Store::job_events_after(const std::string& study_id,
                                                      const std::string& job_id,
                                                      int64_t after_sequence, int limit) {
  if (Status s = check_limit(limit, "limit"); !s) {
    return s.error();
  }
  return impl_->read<std::vector<EventRow>>([&](Connection& c) {
    return or_missing_job(
        c,
        collect<EventRow>(
            c,
            std::string("SELECT ") + kEventColumns +
                " FROM events WHERE study_id = ?1 AND job_id = ?2 AND sequence > ?3 "
                "ORDER BY sequence LIMIT ?4",
            [&](Statement& s) {
              s.bind_text(1, study_id)
                  .bind_text(2, job_id)
                  .bind_int(3, after_sequence)
                  .bind_int(4, limit);
            },
            read_event),
        study_id, job_id);
  });
}

}  // namespace crush::storage
