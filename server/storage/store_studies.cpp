// Store: studies and their jobs (create, read, list, delete, update, build counts).
#include <set>

#include "storage/row_codec.h"
#include "storage/store.h"
#include "storage/store_queries.h"
#include "storage/write_queue.h"

namespace crush::storage {

using namespace detail;
using sql::Connection;
using sql::Statement;

// --- Studies and jobs ---

Result<StudyRow> Store::create_study(StudyRow study, std::vector<JobRow> jobs) {
  if (study.id.empty()) {
    return invalid("study id is empty");
  }
  const int64_t now = now_ms();
  if (study.create_time_ms == 0) {
    study.create_time_ms = now;
  }
  if (study.update_time_ms == 0) {
    study.update_time_ms = study.create_time_ms;
  }
  study.last_sequence = 0;
  std::set<std::string> ids;
  for (JobRow& job : jobs) {
    if (job.study_id.empty()) {
      job.study_id = study.id;
    }
    if (job.study_id != study.id) {
      return invalid("job '" + job.id + "' names study '" + job.study_id + "', not '" + study.id +
                     "'");
    }
    if (job.id.empty()) {
      return invalid("a job of study '" + study.id + "' has an empty id");
    }
    if (!ids.insert(job.id).second) {
      return invalid("job id '" + job.id + "' repeats in study '" + study.id + "'");
    }
    if (!valid_state(job.state)) {
      return invalid("job '" + job.id + "' has invalid state " +
                     std::to_string(static_cast<int>(job.state)));
    }
    if (job.create_time_ms == 0) {
      job.create_time_ms = study.create_time_ms;
    }
    if (job.update_time_ms == 0) {
      job.update_time_ms = job.create_time_ms;
    }
  }
  StudyRow out;
  Status s = impl_->write([&](Connection& c) -> Status {
    if (!study.request_id.empty()) {
      Result<std::optional<StudyRow>> existing = find_study(c, "request_id", study.request_id);
      if (!existing.ok()) {
        return existing.error();
      }
      if (existing->has_value()) {
        out = **existing;
        return Status::Ok();
      }
    }
    if (Result<bool> taken = exists(c, "SELECT 1 FROM studies WHERE id = ?1", study.id);
        !taken.ok() || *taken) {
      return taken.ok()
                 ? Error{ErrorCode::kFailedPrecondition, "study '" + study.id + "' already exists"}
                 : taken.error();
    }
    Result<Statement> ins = c.prepare(
        "INSERT INTO studies (id, scene_json, request_id, sweep_field, sweep_values, "
        "create_time_ms, update_time_ms) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)");
    if (!ins.ok()) {
      return ins.error();
    }
    ins->bind_text(1, study.id).bind_text(2, study.scene_json);
    if (study.request_id.empty()) {
      ins->bind_null(3);
    } else {
      ins->bind_text(3, study.request_id);
    }
    ins->bind_text(4, study.sweep_field)
        .bind_blob(5, encode_doubles(study.sweep_values))
        .bind_int(6, study.create_time_ms)
        .bind_int(7, study.update_time_ms);
    if (Status r = ins->run(); !r) {
      return r;
    }
    Result<Statement> job_ins = c.prepare(
        "INSERT INTO jobs (study_id, id, ordinal, seed, sweep_value, state, error, progress, "
        "step, stop_reason, create_time_ms, update_time_ms, warnings) "
        "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13)");
    if (!job_ins.ok()) {
      return job_ins.error();
    }
    for (size_t i = 0; i < jobs.size(); ++i) {
      const JobRow& j = jobs[i];
      job_ins->bind_text(1, j.study_id)
          .bind_text(2, j.id)
          .bind_int(3, static_cast<int64_t>(i))
          .bind_int(4, to_i64(j.seed))
          .bind_real(5, j.sweep_value)
          .bind_int(6, static_cast<int64_t>(j.state))
          .bind_text(7, j.error)
          .bind_real(8, j.progress)
          .bind_int(9, j.step)
          .bind_text(10, j.stop_reason)
          .bind_int(11, j.create_time_ms)
          .bind_int(12, j.update_time_ms)
          .bind_text(13, join_lines(j.warnings));
      Status r = job_ins->run();
      if (!r) {
        return r;
      }
    }
    out = study;
    return Status::Ok();
  });
  if (!s) {
    return s.error();
  }
  return out;
}

Result<StudyRow> Store::get_study(const std::string& id) {
  return impl_->read<StudyRow>([&](Connection& c) -> Result<StudyRow> {
    Result<std::optional<StudyRow>> found = find_study(c, "id", id);
    if (!found.ok()) {
      return found.error();
    }
    if (!found->has_value()) {
      return not_found("study '" + id + "' not found");
    }
    return std::move(**found);
  });
}

Result<std::vector<StudyRow>> Store::list_studies(int page_size, const std::string& after_id) {
  if (Status s = check_limit(page_size, "page_size"); !s) {
    return s.error();
  }
  return impl_->read<std::vector<StudyRow>>([&](Connection& c) -> Result<std::vector<StudyRow>> {
    if (after_id.empty()) {
      return collect<StudyRow>(
          c,
          std::string("SELECT ") + kStudyColumns +
              " FROM studies ORDER BY create_time_ms, id LIMIT ?1",
          [&](Statement& s) { s.bind_int(1, page_size); }, read_study);
    }
    if (Status s = require_study(c, after_id); !s) {
      return Error{ErrorCode::kNotFound,
                   "page token names study '" + after_id + "', which no longer exists"};
    }
    return collect<StudyRow>(
        c,
        std::string("SELECT ") + kStudyColumns +
            " FROM studies WHERE (create_time_ms, id) > (SELECT create_time_ms, id FROM studies "
            "WHERE id = ?1) ORDER BY create_time_ms, id LIMIT ?2",
        [&](Statement& s) { s.bind_text(1, after_id).bind_int(2, page_size); }, read_study);
  });
}

Result<std::vector<StudyRow>> Store::list_studies_after(int page_size, int64_t after_create_time_ms,
                                                        const std::string& after_id) {
  if (Status s = check_limit(page_size, "page_size"); !s) {
    return s.error();
  }
  return impl_->read<std::vector<StudyRow>>([&](Connection& c) -> Result<std::vector<StudyRow>> {
    return collect<StudyRow>(
        c,
        std::string("SELECT ") + kStudyColumns +
            " FROM studies WHERE (create_time_ms, id) > (?1, ?2) ORDER BY create_time_ms, id "
            "LIMIT ?3",
        [&](Statement& s) {
          s.bind_int(1, after_create_time_ms).bind_text(2, after_id).bind_int(3, page_size);
        },
        read_study);
  });
}

Status Store::delete_study(const std::string& id) {
  return impl_->write([&](Connection& c) -> Status {
    Result<Statement> del = c.prepare("DELETE FROM studies WHERE id = ?1");
    if (!del.ok()) {
      return del.error();
    }
    del->bind_text(1, id);
    if (Status r = del->run(); !r) {
      return r;
    }
    if (del->changes() == 0) {
      return not_found("study '" + id + "' not found");
    }
    return Status::Ok();
  });
}

Result<std::vector<JobRow>> Store::list_jobs(const std::string& study_id) {
  return impl_->read<std::vector<JobRow>>([&](Connection& c) {
    return or_missing_study(c,
                            collect<JobRow>(
                                c,
                                std::string("SELECT ") + kJobColumns +
                                    " FROM jobs WHERE study_id = ?1 ORDER BY ordinal",
                                [&](Statement& s) { s.bind_text(1, study_id); }, read_job),
                            study_id);
  });
}

Result<JobRow> Store::get_job(const std::string& study_id, const std::string& job_id) {
  return impl_->read<JobRow>([&](Connection& c) -> Result<JobRow> {
    Result<std::vector<JobRow>> rows = collect<JobRow>(
        c, std::string("SELECT ") + kJobColumns + " FROM jobs WHERE study_id = ?1 AND id = ?2",
        [&](Statement& s) { s.bind_text(1, study_id).bind_text(2, job_id); }, read_job);
    if (!rows.ok()) {
      return rows.error();
    }
    if (rows->empty()) {
      return not_found(job_name(study_id, job_id) + " not found");
    }
    return std::move(rows->front());
  });
}

namespace {

// Sums (state, count) rows of a "SELECT state, count(*) ... GROUP BY state" query.
Result<JobCounts> counts_by_state(Statement& q) {
  JobCounts counts;
  for (;;) {
    Result<bool> row = q.step();
    if (!row.ok()) {
      return row.error();
    }
    if (!*row) {
      return counts;
    }
    const int n = static_cast<int>(q.integer(1));
    counts.total += n;
    switch (static_cast<JobState>(q.integer(0))) {
      case JobState::kQueued:
        counts.queued += n;
        break;
      case JobState::kRunning:
        counts.running += n;
        break;
      case JobState::kSucceeded:
        counts.succeeded += n;
        break;
      case JobState::kFailed:
        counts.failed += n;
        break;
      case JobState::kCancelling:
        counts.cancelling += n;
        break;
      case JobState::kCancelled:
        counts.cancelled += n;
        break;
    }
  }
}

}  // namespace

Result<JobCounts> Store::job_counts(const std::string& study_id) {
  return impl_->read<JobCounts>([&](Connection& c) -> Result<JobCounts> {
    if (Status s = require_study(c, study_id); !s) {
      return s.error();
    }
    Result<Statement> q =
        c.prepare("SELECT state, count(*) FROM jobs WHERE study_id = ?1 GROUP BY state");
    if (!q.ok()) {
      return q.error();
    }
    q->bind_text(1, study_id);
    return counts_by_state(*q);
  });
}

Result<JobCounts> Store::all_job_counts() {
  return impl_->read<JobCounts>([&](Connection& c) -> Result<JobCounts> {
    Result<Statement> q = c.prepare("SELECT state, count(*) FROM jobs GROUP BY state");
    if (!q.ok()) {
      return q.error();
    }
    return counts_by_state(*q);
  });
}

Status Store::update_job(const JobRow& job) {
  if (!valid_state(job.state)) {
    return invalid(job_name(job.study_id, job.id) + " has invalid state " +
                   std::to_string(static_cast<int>(job.state)));
  }
  const int64_t update_time = job.update_time_ms != 0 ? job.update_time_ms : now_ms();
  return impl_->write([&](Connection& c) -> Status {
    Result<Statement> upd = c.prepare(
        "UPDATE jobs SET state = ?3, error = ?4, progress = ?5, step = ?6, stop_reason = ?7, "
        "update_time_ms = ?8, warnings = ?9, sweep_cap_steps = ?10 WHERE study_id = ?1 AND id = "
        "?2");
    if (!upd.ok()) {
      return upd.error();
    }
    upd->bind_text(1, job.study_id)
        .bind_text(2, job.id)
        .bind_int(3, static_cast<int64_t>(job.state))
        .bind_text(4, job.error)
        .bind_real(5, job.progress)
        .bind_int(6, job.step)
        .bind_text(7, job.stop_reason)
        .bind_int(8, update_time)
        .bind_text(9, join_lines(job.warnings))
        .bind_int(10, job.sweep_cap_steps);
    if (Status r = upd->run(); !r) {
      return r;
    }
    if (upd->changes() == 0) {
      return not_found(job_name(job.study_id, job.id) + " not found");
    }
    Result<Statement> touch =
        c.prepare("UPDATE studies SET update_time_ms = max(update_time_ms, ?2) WHERE id = ?1");
    if (!touch.ok()) {
      return touch.error();
    }
    touch->bind_text(1, job.study_id).bind_int(2, update_time);
    return touch->run();
  });
}

Result<int64_t> Store::begin_build(const std::string& study_id, const std::string& job_id) {
  int64_t attempts = 0;
  Status s = impl_->write([&](Connection& c) -> Status {
    Result<Statement> upd = c.prepare(
        "UPDATE jobs SET build_attempts = build_attempts + 1 WHERE study_id = ?1 AND id = ?2 "
        "RETURNING build_attempts");
    if (!upd.ok()) {
      return upd.error();
    }
    upd->bind_text(1, study_id).bind_text(2, job_id);
    Result<bool> row = upd->step();
    if (!row.ok()) {
      return row.error();
    }
    if (!*row) {
      return not_found(job_name(study_id, job_id) + " not found");
    }
    attempts = upd->integer(0);
    Result<bool> end = upd->step();  // completes the statement
    return end.ok() ? Status::Ok() : Status(end.error());
  });
  if (!s) {
    return s.error();
  }
  return attempts;
}

Status Store::end_build(const std::string& study_id, const std::string& job_id) {
  return impl_->write([&](Connection& c) -> Status {
    Result<Statement> upd =
        c.prepare("UPDATE jobs SET build_attempts = 0 WHERE study_id = ?1 AND id = ?2");
    if (!upd.ok()) {
      return upd.error();
    }
    upd->bind_text(1, study_id).bind_text(2, job_id);
    if (Status r = upd->run(); !r) {
      return r;
    }
    if (upd->changes() == 0) {
      return not_found(job_name(study_id, job_id) + " not found");
    }
    return Status::Ok();
  });
}

Result<std::vector<JobRow>> Store::jobs_in_states(const std::vector<JobState>& states) {
  std::string in;
  for (JobState s : states) {
    if (!valid_state(s)) {
      return invalid("invalid job state " + std::to_string(static_cast<int>(s)));
    }
    in += (in.empty() ? "" : ", ") + std::to_string(static_cast<int>(s));
  }
  if (in.empty()) {
    return std::vector<JobRow>();
  }
  // The list holds only validated small integers, so it is safe to splice into the SQL.
  const std::string sql = "SELECT " + prefixed(kJobColumns, "j.") +
                          " FROM jobs j JOIN studies s ON s.id = j.study_id WHERE j.state IN (" +
                          in + ") ORDER BY s.create_time_ms, s.id, j.ordinal";
  return impl_->read<std::vector<JobRow>>([&](Connection& c) {
    return collect<JobRow>(
        c, sql, [](Statement&) {}, read_job);
  });
}

}  // namespace crush::storage
