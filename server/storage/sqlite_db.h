// Thin RAII wrappers over the sqlite3 C API, private to crush_storage.
//
// A Connection owns one sqlite3 handle and a cache of prepared statements keyed by their SQL text,
// so every statement is compiled once per connection. A Statement borrows a cached handle and
// resets it (and clears its bindings) when it goes out of scope, so a reader never keeps a read
// transaction open by accident. Neither class is thread-safe: one thread uses a connection at a
// time (the store's writer thread, or the reader that leased it from the pool).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <unordered_map>

#include "crush/common/result.h"

struct sqlite3;
struct sqlite3_stmt;

namespace crush::storage::sql {

class Statement;

class Connection {
 public:
  enum class Role { kWriter, kReader };

  // Opens (the writer may create) the file. Sets busy_timeout and extended result codes only:
  // nothing here writes to the file, so a database the caller will refuse stays untouched.
  static Result<std::unique_ptr<Connection>> open(const std::string& path, Role role);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  // Runs one or more statements without results (pragmas, DDL); not cached.
  Status exec(const char* sql);
  // Runs one cached statement to completion (BEGIN, COMMIT, SAVEPOINT ...).
  Status exec_cached(const std::string& sql);
  // A cached prepared statement; error if the SQL does not compile.
  Result<Statement> prepare(const std::string& sql);
  // Reads a single integer (e.g. "PRAGMA user_version").
  Result<int64_t> query_int(const std::string& sql);

  bool in_transaction() const;
  const std::string& path() const { return path_; }
  // An Error for the result code rc, with the connection's message: "<what>: <message>".
  Error error(std::string_view what, int rc) const;

 private:
  Connection(sqlite3* db, std::string path) : db_(db), path_(std::move(path)) {}

  sqlite3* db_;
  std::string path_;
  std::unordered_map<std::string, sqlite3_stmt*> cache_;
};

class Statement {
 public:
  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&&) = delete;
  Statement(const Statement&) = delete;
  ~Statement();  // reset + clear bindings

  // Parameters are 1-based. Values are copied. A NaN is stored as NULL (SQLite has no NaN);
  // real() reads NULL back as NaN. An empty blob is stored as a zero-length blob, not NULL.
  Statement& bind_int(int index, int64_t value);
  Statement& bind_real(int index, double value);
  Statement& bind_text(int index, std::string_view value);
  Statement& bind_blob(int index, const void* data, size_t size);
  Statement& bind_blob(int index, std::string_view bytes) {
    return bind_blob(index, bytes.data(), bytes.size());
  }
  Statement& bind_null(int index);

  // true: a row is available; false: done (the statement is then reset, keeping its bindings,
  // so it can be bound and run again). A failed bind is reported here.
  Result<bool> step();
  // Steps to completion, ignoring rows.
  Status run();
  // Rows changed by the last completed INSERT/UPDATE/DELETE on this connection.
  int64_t changes() const;

  // Columns are 0-based and valid until the next step.
  int64_t integer(int column) const;
  double real(int column) const;
  bool is_null(int column) const;
  std::string text(int column) const;
  std::string_view blob(int column) const;

 private:
  friend class Connection;
  Statement(const Connection* connection, sqlite3* db, sqlite3_stmt* stmt)
      : connection_(connection), db_(db), stmt_(stmt) {}
  void note_bind(int rc, int index);

  const Connection* connection_;
  sqlite3* db_;
  sqlite3_stmt* stmt_;
  int bind_rc_ = 0;  // SQLITE_OK
  int bind_index_ = 0;
};

}  // namespace crush::storage::sql
