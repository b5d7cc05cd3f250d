// Query helpers, private to the store: a SELECT collected into rows, the existence checks that
// tell "no rows" from "no such study or job", and the INSERT of a row below an existing job.
// Every one runs on the connection it is given, inside the caller's transaction.
#pragma once

#include <optional>
#include <set>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "crush/common/result.h"
#include "storage/row_codec.h"
#include "storage/sqlite_db.h"
#include "storage/store.h"

namespace crush::storage::detail {

// Runs a query and collects every row with read(statement) -> T or Result<T>.
template <typename T, typename Bind, typename Read>
Result<std::vector<T>> collect(sql::Connection& c, const std::string& sql, Bind&& bind,
                               Read&& read) {
  Result<sql::Statement> stmt = c.prepare(sql);
  if (!stmt.ok()) {
    return stmt.error();
  }
  bind(*stmt);
  std::vector<T> rows;
  for (;;) {
    Result<bool> row = stmt->step();
    if (!row.ok()) {
      return row.error();
    }
    if (!*row) {
      return rows;
    }
    if constexpr (std::is_same_v<decltype(read(*stmt)), T>) {
      rows.push_back(read(*stmt));
    } else {
      auto value = read(*stmt);
      if (!value.ok()) {
        return value.error();
      }
      rows.push_back(std::move(value).value());
    }
  }
}

// Whether `sql` (with ?1 = a and, if given, ?2 = *b) returns a row.
Result<bool> exists(sql::Connection& c, const std::string& sql, const std::string& a,
                    const std::string* b = nullptr);
// kNotFound naming the study or job when it does not exist.
Status require_study(sql::Connection& c, const std::string& study_id);
Status require_job(sql::Connection& c, const std::string& study_id, const std::string& job_id);
// The study whose `column` (id or request_id) is `value`; nullopt if none.
Result<std::optional<StudyRow>> find_study(sql::Connection& c, const std::string& column,
                                           const std::string& value);

// A study-level read that came back empty: tell "no rows" from "no such study".
template <typename T>
Result<std::vector<T>> or_missing_study(sql::Connection& c, Result<std::vector<T>> rows,
                                        const std::string& study_id) {
  if (rows.ok() && rows->empty()) {
    if (Status s = require_study(c, study_id); !s) {
      return s.error();
    }
  }
  return rows;
}

template <typename T>
Result<std::vector<T>> or_missing_job(sql::Connection& c, Result<std::vector<T>> rows,
                                      const std::string& study_id, const std::string& job_id) {
  if (rows.ok() && rows->empty()) {
    if (Status s = require_job(c, study_id, job_id); !s) {
      return s.error();
    }
  }
  return rows;
}

// One INSERT OR REPLACE of a row that belongs to an existing job (kNotFound otherwise).
template <typename Bind>
Status insert_below_job(sql::Connection& c, const std::string& study_id, const std::string& job_id,
                        const char* sql, Bind&& bind) {
  if (Status s = require_job(c, study_id, job_id); !s) {
    return s;
  }
  Result<sql::Statement> ins = c.prepare(sql);
  if (!ins.ok()) {
    return ins.error();
  }
  bind(*ins);
  return ins->run();
}

// Checks each distinct (study, job) of rows once, inside the write transaction.
template <typename Rows>
Status require_jobs(sql::Connection& c, const Rows& rows) {
  std::set<std::pair<std::string, std::string>> seen;
  for (const auto& r : rows) {
    if (seen.emplace(r.study_id, r.job_id).second) {
      if (Status s = require_job(c, r.study_id, r.job_id); !s) {
        return s;
      }
    }
  }
  return Status::Ok();
}

}  // namespace crush::storage::detail
