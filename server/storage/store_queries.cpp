#include "storage/store_queries.h"

namespace crush::storage::detail {

using sql::Connection;
using sql::Statement;

Result<bool> exists(Connection& c, const std::string& sql, const std::string& a,
                    const std::string* b) {
  Result<Statement> stmt = c.prepare(sql);
  if (!stmt.ok()) {
    return stmt.error();
  }
  stmt->bind_text(1, a);
  if (b != nullptr) {
    stmt->bind_text(2, *b);
  }
  return stmt->step();
}

Status require_study(Connection& c, const std::string& study_id) {
  Result<bool> found = exists(c, "SELECT 1 FROM studies WHERE id = ?1", study_id);
  if (!found.ok()) {
    return found.error();
  }
  if (!*found) {
    return not_found("study '" + study_id + "' not found");
  }
  return Status::Ok();
}

Status require_job(Connection& c, const std::string& study_id, const std::string& job_id) {
  Result<bool> found =
      exists(c, "SELECT 1 FROM jobs WHERE study_id = ?1 AND id = ?2", study_id, &job_id);
  if (!found.ok()) {
    return found.error();
  }
  if (!*found) {
    return not_found(job_name(study_id, job_id) + " not found");
  }
  return Status::Ok();
}

Result<std::optional<StudyRow>> find_study(Connection& c, const std::string& column,
                                           const std::string& value) {
  Result<Statement> stmt =
      c.prepare(std::string("SELECT ") + kStudyColumns + " FROM studies WHERE " + column + " = ?1");
  if (!stmt.ok()) {
    return stmt.error();
  }
  stmt->bind_text(1, value);
  Result<bool> row = stmt->step();
  if (!row.ok()) {
    return row.error();
  }
  if (!*row) {
    return std::optional<StudyRow>();
  }
  Result<StudyRow> study = read_study(*stmt);
  if (!study.ok()) {
    return study.error();
  }
  return std::optional<StudyRow>(std::move(study).value());
}

}  // namespace crush::storage::detail
