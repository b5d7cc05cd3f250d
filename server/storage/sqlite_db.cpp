#include "storage/sqlite_db.h"

#include <cmath>
#include <limits>
#include <utility>

#include <sqlite3.h>

namespace crush::storage::sql {
namespace {

constexpr int kBusyTimeoutMs = 10000;

ErrorCode code_for(int rc) {
  switch (rc & 0xff) {
    case SQLITE_FULL:
    case SQLITE_NOMEM:
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
    case SQLITE_TOOBIG:
      return ErrorCode::kResourceExhausted;
    case SQLITE_CONSTRAINT:
    case SQLITE_NOTADB:
    case SQLITE_CORRUPT:
    case SQLITE_READONLY:
    case SQLITE_CANTOPEN:
      return ErrorCode::kFailedPrecondition;
    default:
      return ErrorCode::kInternal;
  }
}

}  // namespace

Result<std::unique_ptr<Connection>> Connection::open(const std::string& path, Role role) {
  if (sqlite3_threadsafe() == 0) {
    return Error::internal("the linked SQLite library was built without thread support");
  }
  int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_NOMUTEX;
  if (role == Role::kWriter) {
    flags |= SQLITE_OPEN_CREATE;
  }
  sqlite3* db = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &db, flags, nullptr);
  if (rc != SQLITE_OK) {
    std::string message = db != nullptr ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
    sqlite3_close(db);
    return Error{code_for(rc), "cannot open database '" + path + "': " + message};
  }
  sqlite3_extended_result_codes(db, 1);
  sqlite3_busy_timeout(db, kBusyTimeoutMs);
  return std::unique_ptr<Connection>(new Connection(db, path));
}

Connection::~Connection() {
  for (auto& [sql, stmt] : cache_) {
    sqlite3_finalize(stmt);
  }
  cache_.clear();
  sqlite3_close_v2(db_);
}

Error Connection::error(std::string_view what, int rc) const {
  std::string message(what);
  message += ": ";
  message += sqlite3_errmsg(db_);
  const int extended = sqlite3_extended_errcode(db_);
  if (extended != 0 && (extended & 0xff) == (rc & 0xff) && extended != rc) {
    message += " (";
    message += sqlite3_errstr(extended);
    message += ")";
  }
  message += " [" + path_ + "]";
  return Error{code_for(rc), std::move(message)};
}

Status Connection::exec(const char* sql) {
  char* raw = nullptr;
  const int rc = sqlite3_exec(db_, sql, nullptr, nullptr, &raw);
  if (rc != SQLITE_OK) {
    std::string message = raw != nullptr ? raw : sqlite3_errstr(rc);
    sqlite3_free(raw);
    return Error{code_for(rc), message + " [" + path_ + "]"};
  }
  return Status::Ok();
}

Status Connection::exec_cached(const std::string& sql) {
  Result<Statement> stmt = prepare(sql);
  if (!stmt.ok()) {
    return stmt.error();
  }
  return stmt->run();
}

Result<Statement> Connection::prepare(const std::string& sql) {
  auto it = cache_.find(sql);
  if (it == cache_.end()) {
    sqlite3_stmt* stmt = nullptr;
    const int rc = sqlite3_prepare_v3(db_, sql.c_str(), static_cast<int>(sql.size() + 1),
                                      SQLITE_PREPARE_PERSISTENT, &stmt, nullptr);
    if (rc != SQLITE_OK) {
      return error("cannot prepare \"" + sql.substr(0, 60) + "\"", rc);
    }
    if (stmt == nullptr) {
      return Error::internal("empty SQL statement");
    }
    it = cache_.emplace(sql, stmt).first;
  } else if (sqlite3_stmt_busy(it->second) != 0) {
    // A cached statement is still being stepped by an enclosing caller: a bug in the store.
    return Error::internal("statement reused while active: " + sql.substr(0, 60));
  }
  return Statement(this, db_, it->second);
}

Result<int64_t> Connection::query_int(const std::string& sql) {
  Result<Statement> stmt = prepare(sql);
  if (!stmt.ok()) {
    return stmt.error();
  }
  Result<bool> row = stmt->step();
  if (!row.ok()) {
    return row.error();
  }
  if (!*row) {
    return Error::internal("no result from \"" + sql + "\"");
  }
  return stmt->integer(0);
}

bool Connection::in_transaction() const {
  return sqlite3_get_autocommit(db_) == 0;
}

Statement::Statement(Statement&& other) noexcept
    : connection_(other.connection_),
      db_(other.db_),
      stmt_(std::exchange(other.stmt_, nullptr)),
      bind_rc_(other.bind_rc_),
      bind_index_(other.bind_index_) {}

Statement::~Statement() {
  if (stmt_ != nullptr) {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
}

void Statement::note_bind(int rc, int index) {
  if (rc != SQLITE_OK && bind_rc_ == SQLITE_OK) {
    bind_rc_ = rc;
    bind_index_ = index;
  }
}

Statement& Statement::bind_int(int index, int64_t value) {
  note_bind(sqlite3_bind_int64(stmt_, index, value), index);
  return *this;
}

Statement& Statement::bind_real(int index, double value) {
  note_bind(std::isnan(value) ? sqlite3_bind_null(stmt_, index)
                              : sqlite3_bind_double(stmt_, index, value),
            index);
  return *this;
}

Statement& Statement::bind_text(int index, std::string_view value) {
  note_bind(
      sqlite3_bind_text64(stmt_, index, value.data(), value.size(), SQLITE_TRANSIENT, SQLITE_UTF8),
      index);
  return *this;
}

Statement& Statement::bind_blob(int index, const void* data, size_t size) {
  note_bind(size == 0 ? sqlite3_bind_zeroblob(stmt_, index, 0)
                      : sqlite3_bind_blob64(stmt_, index, data, size, SQLITE_TRANSIENT),
            index);
  return *this;
}

Statement& Statement::bind_null(int index) {
  note_bind(sqlite3_bind_null(stmt_, index), index);
  return *this;
}

Result<bool> Statement::step() {
  if (bind_rc_ != SQLITE_OK) {
    return Error{code_for(bind_rc_), std::string("cannot bind parameter ") +
                                         std::to_string(bind_index_) + ": " +
                                         sqlite3_errstr(bind_rc_)};
  }
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) {
    return true;
  }
  if (rc == SQLITE_DONE) {
    sqlite3_reset(stmt_);  // ready to be re-bound and run again; bindings are kept
    return false;
  }
  Error error = connection_->error("SQLite error", rc);
  sqlite3_reset(stmt_);
  return error;
}

Status Statement::run() {
  for (;;) {
    Result<bool> row = step();
    if (!row.ok()) {
      return row.error();
    }
    if (!*row) {
      return Status::Ok();
    }
  }
}

int64_t Statement::changes() const {
  return sqlite3_changes64(db_);
}

int64_t Statement::integer(int column) const {
  return sqlite3_column_int64(stmt_, column);
}

double Statement::real(int column) const {
  if (sqlite3_column_type(stmt_, column) == SQLITE_NULL) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  return sqlite3_column_double(stmt_, column);
}

bool Statement::is_null(int column) const {
  return sqlite3_column_type(stmt_, column) == SQLITE_NULL;
}

std::string Statement::text(int column) const {
  const unsigned char* data = sqlite3_column_text(stmt_, column);
  const int size = sqlite3_column_bytes(stmt_, column);
  if (data == nullptr || size <= 0) {
    return {};
  }
  return std::string(reinterpret_cast<const char*>(data), static_cast<size_t>(size));
}

std::string_view Statement::blob(int column) const {
  const void* data = sqlite3_column_blob(stmt_, column);
  const int size = sqlite3_column_bytes(stmt_, column);
  if (data == nullptr || size <= 0) {
    return {};
  }
  return std::string_view(static_cast<const char*>(data), static_cast<size_t>(size));
}

}  // namespace crush::storage::sql
