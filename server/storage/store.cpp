#include "storage/store.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <exception>
#include <functional>
#include <future>
#include <limits>
#include <mutex>
#include <set>
#include <thread>
#include <utility>

#include "storage/schema.h"
#include "storage/sqlite_db.h"

namespace crush::storage {

using sql::Connection;
using sql::Statement;

namespace {

constexpr size_t kMaxBatch = 1024;     // calls per transaction at most
constexpr size_t kMaxIdleReaders = 4;  // reader connections kept open between calls

int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

int64_t to_i64(uint64_t v) {
  return static_cast<int64_t>(v);
}  // bit pattern (C++20: modular)
uint64_t to_u64(int64_t v) {
  return static_cast<uint64_t>(v);
}

// Little-endian IEEE-754 doubles, independent of the host's byte order.
std::string encode_doubles(const std::vector<double>& values) {
  std::string bytes(values.size() * 8, '\0');
  for (size_t i = 0; i < values.size(); ++i) {
    const auto bits = std::bit_cast<uint64_t>(values[i]);
    for (size_t b = 0; b < 8; ++b) {
      bytes[8 * i + b] = static_cast<char>((bits >> (8 * b)) & 0xffu);
    }
  }
  return bytes;
}

Result<std::vector<double>> decode_doubles(std::string_view bytes, const char* what) {
  if (bytes.size() % 8 != 0) {
    return Error::internal(std::string("corrupt ") + what + ": " + std::to_string(bytes.size()) +
                           " bytes is not a whole number of doubles");
  }
  std::vector<double> values(bytes.size() / 8);
  for (size_t i = 0; i < values.size(); ++i) {
    uint64_t bits = 0;
    for (size_t b = 0; b < 8; ++b) {
      bits |= static_cast<uint64_t>(static_cast<unsigned char>(bytes[8 * i + b])) << (8 * b);
    }
    values[i] = std::bit_cast<double>(bits);
  }
  return values;
}

bool valid_state(JobState s) {
  const int v = static_cast<int>(s);
  return v >= 1 && v <= 6;
}

Error not_found(const std::string& what) {
  return Error{ErrorCode::kNotFound, what};
}
Error invalid(const std::string& what) {
  return Error::invalid_argument(what);
}

std::string job_name(const std::string& study_id, const std::string& job_id) {
  return "job '" + job_id + "' of study '" + study_id + "'";
}

Status check_limit(int limit, const char* what) {
  if (limit <= 0) {
    return invalid(std::string(what) + " must be positive, got " + std::to_string(limit));
  }
  return Status::Ok();
}

// --- Row readers (column order fixed by the SELECTs below) ---

constexpr const char* kStudyColumns =
    "id, scene_json, coalesce(request_id, ''), sweep_field, sweep_values, create_time_ms, "
    "update_time_ms, last_sequence";

Result<StudyRow> read_study(const Statement& s) {
  StudyRow row;
  row.id = s.text(0);
  row.scene_json = s.text(1);
  row.request_id = s.text(2);
  row.sweep_field = s.text(3);
  Result<std::vector<double>> sweep = decode_doubles(s.blob(4), "sweep values");
  if (!sweep.ok()) {
    return sweep.error();
  }
  row.sweep_values = std::move(sweep).value();
  row.create_time_ms = s.integer(5);
  row.update_time_ms = s.integer(6);
  row.last_sequence = s.integer(7);
  return row;
}

constexpr const char* kJobColumns =
    "study_id, id, seed, sweep_value, state, error, progress, step, stop_reason, create_time_ms, "
    "update_time_ms, warnings, sweep_cap_steps";

// A job's warnings are one TEXT cell: the sentences joined by newlines (they hold none).
std::string join_lines(const std::vector<std::string>& lines) {
  std::string text;
  for (const std::string& line : lines)
    text += (text.empty() ? "" : "\n") + line;
  return text;
}

std::vector<std::string> split_lines(const std::string& text) {
  std::vector<std::string> lines;
  for (size_t begin = 0; begin < text.size();) {
    const size_t end = std::min(text.find('\n', begin), text.size());
    lines.push_back(text.substr(begin, end - begin));
    begin = end + 1;
  }
  return lines;
}

JobRow read_job(const Statement& s) {
  JobRow row;
  row.study_id = s.text(0);
  row.id = s.text(1);
  row.seed = to_u64(s.integer(2));
  row.sweep_value = s.real(3);
  row.state = static_cast<JobState>(s.integer(4));
  row.error = s.text(5);
  row.progress = s.real(6);
  row.step = s.integer(7);
  row.stop_reason = s.text(8);
  row.create_time_ms = s.integer(9);
  row.update_time_ms = s.integer(10);
  row.warnings = split_lines(s.text(11));
  row.sweep_cap_steps = s.integer(12);
  return row;
}

constexpr const char* kEventColumns = "study_id, sequence, job_id, time_ms, kind, payload";

EventRow read_event(const Statement& s) {
  EventRow row;
  row.study_id = s.text(0);
  row.sequence = s.integer(1);
  row.job_id = s.text(2);
  row.time_ms = s.integer(3);
  row.kind = static_cast<int>(s.integer(4));
  row.payload = std::string(s.blob(5));
  return row;
}

constexpr const char* kPsdColumns =
    "study_id, job_id, snapshot, trigger, target, plate_height, plate_force, diameters, volumes, "
    "step";

Result<PsdRow> read_psd(const Statement& s) {
  PsdRow row;
  row.study_id = s.text(0);
  row.job_id = s.text(1);
  row.index = static_cast<int>(s.integer(2));
  row.trigger = s.text(3);
  row.target = s.real(4);
  row.plate_height = s.real(5);
  row.plate_force = s.real(6);
  Result<std::vector<double>> d = decode_doubles(s.blob(7), "PSD diameters");
  if (!d.ok()) {
    return d.error();
  }
  Result<std::vector<double>> v = decode_doubles(s.blob(8), "PSD volumes");
  if (!v.ok()) {
    return v.error();
  }
  row.diameters = std::move(d).value();
  row.volumes = std::move(v).value();
  row.step = s.integer(9);
  return row;
}

// Runs a query and collects every row with read(statement) -> T or Result<T>.
template <typename T, typename Bind, typename Read>
Result<std::vector<T>> collect(Connection& c, const std::string& sql, Bind&& bind, Read&& read) {
  Result<Statement> stmt = c.prepare(sql);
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

Result<bool> exists(Connection& c, const std::string& sql, const std::string& a,
                    const std::string* b = nullptr) {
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

// A study-level read that came back empty: tell "no rows" from "no such study".
template <typename T>
Result<std::vector<T>> or_missing_study(Connection& c, Result<std::vector<T>> rows,
                                        const std::string& study_id) {
  if (rows.ok() && rows->empty()) {
    if (Status s = require_study(c, study_id); !s) {
      return s.error();
    }
  }
  return rows;
}

template <typename T>
Result<std::vector<T>> or_missing_job(Connection& c, Result<std::vector<T>> rows,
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
Status insert_below_job(Connection& c, const std::string& study_id, const std::string& job_id,
                        const char* sql, Bind&& bind) {
  if (Status s = require_job(c, study_id, job_id); !s) {
    return s;
  }
  Result<Statement> ins = c.prepare(sql);
  if (!ins.ok()) {
    return ins.error();
  }
  bind(*ins);
  return ins->run();
}

struct WriteTask {
  std::function<Status(Connection&)> apply;
  std::promise<Status> done;
  Status status;
};

}  // namespace

// ---------------------------------------------------------------------------------------------

class Store::Impl {
 public:
  explicit Impl(std::unique_ptr<Connection> writer) : writer_(std::move(writer)) {
    path_ = writer_->path();
    thread_ = std::thread([this] { writer_loop(); });
  }
  ~Impl() { close(); }

  // Queues a write and blocks until it is committed (or failed). apply runs on the writer
  // thread inside a transaction and may run twice (retry after a failed COMMIT), so it must
  // (re)set its outputs on every run.
  Status write(std::function<Status(Connection&)> apply) {
    auto task = std::make_unique<WriteTask>();
    task->apply = std::move(apply);
    std::future<Status> done = task->done.get_future();
    const auto started = std::chrono::steady_clock::now();
    {
      std::lock_guard lock(mu_);
      if (stopping_) {
        return closed_error();
      }
      queue_.push_back(std::move(task));
      write_calls_.fetch_add(1, std::memory_order_relaxed);
    }
    cv_.notify_one();
    Status status = done.get();
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    {
      std::lock_guard lock(latency_mu_);
      writes_completed_ += 1;
      write_seconds_ += seconds;
    }
    return status;
  }

  // Runs fn(connection) -> Result<T> on a leased reader inside one read transaction.
  template <typename T, typename Fn>
  Result<T> read(Fn&& fn) {
    Result<std::unique_ptr<Connection>> leased = acquire();
    if (!leased.ok()) {
      return leased.error();
    }
    std::unique_ptr<Connection> c = std::move(leased).value();
    Result<T> result = Error::internal("read did not run");
    try {
      if (Status begin = c->exec_cached("BEGIN"); !begin) {
        result = begin.error();
      } else {
        result = fn(*c);
        if (Status commit = c->exec_cached("COMMIT"); !commit && result.ok()) {
          result = commit.error();
        }
      }
    } catch (const std::exception& e) {
      result = Error::internal(std::string("store read failed: ") + e.what());
    }
    if (c->in_transaction()) {
      (void)c->exec_cached("ROLLBACK");
    }
    release(std::move(c));
    return result;
  }

  void close() {
    std::lock_guard closing(close_mu_);  // concurrent close() calls wait for the first
    {
      std::lock_guard lock(mu_);
      stopping_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) {
      thread_.join();
    }
    std::vector<std::unique_ptr<Connection>> idle;
    {
      std::lock_guard lock(pool_mu_);
      pool_closed_ = true;
      idle.swap(idle_);
    }
    idle.clear();
    writer_.reset();  // the last connection to close checkpoints the WAL into the file
  }

  StoreStats stats() const {
    StoreStats s;
    s.write_calls = write_calls_.load();
    s.transactions = transactions_.load();
    s.largest_batch = largest_batch_.load();
    std::lock_guard lock(latency_mu_);
    s.writes_completed = writes_completed_;
    s.write_seconds = write_seconds_;
    return s;
  }

  const std::string& path() const { return path_; }

 private:
  Error closed_error() const {
    return Error{ErrorCode::kFailedPrecondition, "store '" + path_ + "' is closed"};
  }

  Result<std::unique_ptr<Connection>> acquire() {
    {
      std::lock_guard lock(pool_mu_);
      if (pool_closed_) {
        return closed_error();
      }
      if (!idle_.empty()) {
        std::unique_ptr<Connection> c = std::move(idle_.back());
        idle_.pop_back();
        return c;
      }
    }
    Result<std::unique_ptr<Connection>> c = Connection::open(path_, Connection::Role::kReader);
    if (!c.ok()) {
      return c.error();
    }
    if (Status s = prepare_reader(**c); !s) {
      return s.error();
    }
    return c;
  }

  void release(std::unique_ptr<Connection> c) {
    std::lock_guard lock(pool_mu_);
    if (!pool_closed_ && idle_.size() < kMaxIdleReaders) {
      idle_.push_back(std::move(c));
    }
    // otherwise c closes here
  }

  void writer_loop() {
    for (;;) {
      std::vector<std::unique_ptr<WriteTask>> batch;
      {
        std::unique_lock lock(mu_);
        cv_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
        if (queue_.empty()) {
          return;  // stopping, and everything queued before is committed
        }
        while (!queue_.empty() && batch.size() < kMaxBatch) {
          batch.push_back(std::move(queue_.front()));
          queue_.pop_front();
        }
      }
      run_batch(batch);
    }
  }

  Status apply_one(WriteTask& task) {
    try {
      return task.apply(*writer_);
    } catch (const std::exception& e) {
      return Error::internal(std::string("store write failed: ") + e.what());
    }
  }

  // One transaction over tasks, each in its own savepoint. Sets each task's status; returns the
  // transaction's outcome (BEGIN/COMMIT or a failure that aborted the whole transaction).
  Status run_transaction(const std::vector<WriteTask*>& tasks) {
    Connection& c = *writer_;
    if (Status begin = c.exec_cached("BEGIN IMMEDIATE"); !begin) {
      return begin;
    }
    Status outcome;
    for (WriteTask* task : tasks) {
      if (Status sp = c.exec_cached("SAVEPOINT call"); !sp) {
        outcome = sp;
        break;
      }
      task->status = apply_one(*task);
      if (!c.in_transaction()) {  // SQLite rolled the whole transaction back (I/O error, full)
        outcome = task->status.ok() ? Status(Error::internal("transaction aborted")) : task->status;
        break;
      }
      if (!task->status.ok()) {
        if (Status undo = c.exec_cached("ROLLBACK TO call"); !undo) {
          outcome = undo;
          break;
        }
      }
      if (Status rel = c.exec_cached("RELEASE call"); !rel) {
        outcome = rel;
        break;
      }
    }
    if (outcome.ok()) {
      outcome = c.exec_cached("COMMIT");
      if (outcome.ok()) {
        transactions_.fetch_add(1, std::memory_order_relaxed);
        uint64_t largest = largest_batch_.load();
        while (tasks.size() > largest &&
               !largest_batch_.compare_exchange_weak(largest, tasks.size())) {
        }
        return outcome;
      }
    }
    if (c.in_transaction()) {
      (void)c.exec_cached("ROLLBACK");
    }
    return outcome;
  }

  void run_batch(std::vector<std::unique_ptr<WriteTask>>& batch) {
    std::vector<WriteTask*> tasks;
    for (auto& t : batch) {
      tasks.push_back(t.get());
    }
    const Status tx = run_transaction(tasks);
    if (tx.ok()) {
      for (WriteTask* t : tasks) {
        t->done.set_value(t->status);
      }
      return;
    }
    if (tasks.size() > 1) {
      // Nothing of the batch was committed: retry each call alone, so that the failure reaches
      // the call that caused it and the others still commit.
      for (WriteTask* t : tasks) {
        t->status = Status::Ok();
        const Status alone = run_transaction({t});
        t->done.set_value(!t->status.ok() ? t->status : alone);
      }
      return;
    }
    tasks.front()->done.set_value(!tasks.front()->status.ok() ? tasks.front()->status : tx);
  }

  std::string path_;
  std::unique_ptr<Connection> writer_;  // used only by thread_ once it runs
  std::thread thread_;

  std::mutex close_mu_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::unique_ptr<WriteTask>> queue_;
  bool stopping_ = false;

  std::mutex pool_mu_;
  std::vector<std::unique_ptr<Connection>> idle_;
  bool pool_closed_ = false;

  std::atomic<uint64_t> write_calls_{0};
  std::atomic<uint64_t> transactions_{0};
  std::atomic<uint64_t> largest_batch_{0};
  mutable std::mutex latency_mu_;
  uint64_t writes_completed_ = 0;
  double write_seconds_ = 0.0;
};

// ---------------------------------------------------------------------------------------------

Result<std::unique_ptr<Store>> Store::open(const std::string& path) {
  try {
    Result<std::unique_ptr<Connection>> writer = Connection::open(path, Connection::Role::kWriter);
    if (!writer.ok()) {
      return writer.error();
    }
    if (Status s = prepare_database(**writer); !s) {
      return s.error();
    }
    return std::unique_ptr<Store>(new Store(std::make_unique<Impl>(std::move(writer).value())));
  } catch (const std::exception& e) {
    return Error::internal("cannot open store '" + path + "': " + e.what());
  }
}

Store::Store(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Store::~Store() {
  close();
}
void Store::close() {
  impl_->close();
}
StoreStats Store::stats() const {
  return impl_->stats();
}
const std::string& Store::path() const {
  return impl_->path();
}

Result<int> Store::schema_version() {
  return impl_->read<int>([](Connection& c) -> Result<int> {
    Result<int64_t> v = c.query_int("PRAGMA user_version");
    if (!v.ok()) {
      return v.error();
    }
    return static_cast<int>(*v);
  });
}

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
        "update_time_ms = ?8, warnings = ?9, sweep_cap_steps = ?10 WHERE study_id = ?1 AND id = ?2");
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

// --- Leases ---

namespace {

constexpr const char* kLeaseColumns =
    "j.study_id, j.id, j.lease_id, j.lease_holder, j.lease_remote, j.lease_expiry_ms, "
    "j.lease_count";

JobLease read_lease(const Statement& s) {
  JobLease lease;
  lease.study_id = s.text(0);
  lease.job_id = s.text(1);
  lease.lease_id = s.text(2);
  lease.holder = s.text(3);
  lease.remote = s.integer(4) != 0;
  lease.expiry_ms = s.integer(5);
  lease.count = s.integer(6);
  return lease;
}

Error lease_lost(const std::string& study_id, const std::string& job_id,
                 const std::string& lease_id) {
  return Error{ErrorCode::kFailedPrecondition,
               "lease lost: " + job_name(study_id, job_id) + " no longer holds lease '" +
                   lease_id + "' (it expired or the job was leased again)"};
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
  // The columns read_job reads, from kJobColumns (the one list of them), each as j.<column>.
  std::string columns = "j.";
  for (const char* c = kJobColumns; *c != '\0'; ++c) {
    columns += *c;
    if (*c == ' ')
      columns += "j.";
  }
  const std::string sql = "SELECT " + columns +
                          " FROM jobs j JOIN studies s ON s.id = j.study_id WHERE j.state IN (" +
                          in + ") ORDER BY s.create_time_ms, s.id, j.ordinal";
  return impl_->read<std::vector<JobRow>>([&](Connection& c) {
    return collect<JobRow>(
        c, sql, [](Statement&) {}, read_job);
  });
}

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

// --- Results ---

namespace {

// Checks each distinct (study, job) of rows once, inside the write transaction.
template <typename Rows>
Status require_jobs(Connection& c, const Rows& rows) {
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

}  // namespace

Status Store::append_series(std::vector<SeriesRow> rows) {
  if (rows.empty()) {
    return Status::Ok();
  }
  return impl_->write([&](Connection& c) -> Status {
    if (Status s = require_jobs(c, rows); !s) {
      return s;
    }
    Result<Statement> ins = c.prepare(
        "INSERT OR REPLACE INTO series (study_id, job_id, step, time, plate_displacement, "
        "plate_height, plate_force, plate_force_peak, fracture_area, fragments, kinetic_energy, "
        "sweeps, residual, steps_per_second, phase, progress, inertial_number, stop_reason) "
        "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, "
        "?18)");
    if (!ins.ok()) {
      return ins.error();
    }
    for (const SeriesRow& r : rows) {
      ins->bind_text(1, r.study_id)
          .bind_text(2, r.job_id)
          .bind_int(3, r.step)
          .bind_real(4, r.time)
          .bind_real(5, r.plate_displacement)
          .bind_real(6, r.plate_height)
          .bind_real(7, r.plate_force)
          .bind_real(8, r.plate_force_peak)
          .bind_real(9, r.fracture_area)
          .bind_int(10, r.fragments)
          .bind_real(11, r.kinetic_energy)
          .bind_int(12, r.sweeps)
          .bind_real(13, r.residual)
          .bind_real(14, r.steps_per_second)
          .bind_int(15, r.phase)
          .bind_real(16, r.progress)
          .bind_real(17, r.inertial_number)
          .bind_text(18, r.stop_reason);
      if (Status s = ins->run(); !s) {
        return s;
      }
    }
    return Status::Ok();
  });
}

Result<std::vector<SeriesRow>> Store::series(const std::string& study_id, const std::string& job_id,
                                             int64_t after_step, int limit) {
  if (Status s = check_limit(limit, "limit"); !s) {
    return s.error();
  }
  return impl_->read<std::vector<SeriesRow>>([&](Connection& c) {
    return or_missing_job(
        c,
        collect<SeriesRow>(
            c,
            "SELECT study_id, job_id, step, time, plate_displacement, plate_height, plate_force, "
            "plate_force_peak, fracture_area, fragments, kinetic_energy, sweeps, residual, "
            "steps_per_second, phase, progress, inertial_number, stop_reason FROM series "
            "WHERE study_id = ?1 AND job_id = ?2 "
            "AND step > ?3 "
            "ORDER BY step LIMIT ?4",
            [&](Statement& s) {
              s.bind_text(1, study_id)
                  .bind_text(2, job_id)
                  .bind_int(3, after_step)
                  .bind_int(4, limit);
            },
            [](const Statement& s) {
              SeriesRow r;
              r.study_id = s.text(0);
              r.job_id = s.text(1);
              r.step = s.integer(2);
              r.time = s.real(3);
              r.plate_displacement = s.real(4);
              r.plate_height = s.real(5);
              r.plate_force = s.real(6);
              r.plate_force_peak = s.real(7);
              r.fracture_area = s.real(8);
              r.fragments = s.integer(9);
              r.kinetic_energy = s.real(10);
              r.sweeps = s.integer(11);
              r.residual = s.real(12);
              r.steps_per_second = s.real(13);
              r.phase = static_cast<int>(s.integer(14));
              r.progress = s.real(15);
              r.inertial_number = s.real(16);
              r.stop_reason = s.text(17);
              return r;
            }),
        study_id, job_id);
  });
}

Status Store::save_psd(PsdRow row) {
  if (row.diameters.size() != row.volumes.size()) {
    return invalid("PSD snapshot " + std::to_string(row.index) + " of " +
                   job_name(row.study_id, row.job_id) + " has " +
                   std::to_string(row.diameters.size()) + " diameters but " +
                   std::to_string(row.volumes.size()) + " volumes");
  }
  const std::string diameters = encode_doubles(row.diameters);
  const std::string volumes = encode_doubles(row.volumes);
  return impl_->write([&](Connection& c) -> Status {
    return insert_below_job(
        c, row.study_id, row.job_id,
        "INSERT OR REPLACE INTO psd_snapshots (study_id, job_id, snapshot, trigger, target, "
        "plate_height, plate_force, diameters, volumes, step) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, "
        "?8, ?9, ?10)",
        [&](Statement& ins) {
          ins.bind_text(1, row.study_id)
              .bind_text(2, row.job_id)
              .bind_int(3, row.index)
              .bind_text(4, row.trigger)
              .bind_real(5, row.target)
              .bind_real(6, row.plate_height)
              .bind_real(7, row.plate_force)
              .bind_blob(8, diameters)
              .bind_blob(9, volumes)
              .bind_int(10, row.step);
        });
  });
}

Result<std::vector<PsdRow>> Store::psds(const std::string& study_id, const std::string& job_id) {
  return impl_->read<std::vector<PsdRow>>([&](Connection& c) {
    return or_missing_job(
        c,
        collect<PsdRow>(
            c,
            std::string("SELECT ") + kPsdColumns +
                " FROM psd_snapshots WHERE study_id = ?1 AND job_id = ?2 "
                "ORDER BY snapshot",
            [&](Statement& s) { s.bind_text(1, study_id).bind_text(2, job_id); }, read_psd),
        study_id, job_id);
  });
}

Result<std::vector<PsdRow>> Store::study_psds(const std::string& study_id) {
  return impl_->read<std::vector<PsdRow>>([&](Connection& c) {
    return or_missing_study(
        c,
        collect<PsdRow>(
            c,
            std::string("SELECT p.study_id, p.job_id, p.snapshot, p.trigger, p.target, "
                        "p.plate_height, p.plate_force, p.diameters, p.volumes, p.step ") +
                "FROM psd_snapshots p JOIN jobs j ON j.study_id = p.study_id AND "
                "j.id = p.job_id WHERE p.study_id = ?1 ORDER BY j.ordinal, p.snapshot",
            [&](Statement& s) { s.bind_text(1, study_id); }, read_psd),
        study_id);
  });
}

constexpr const char* kNetworkColumns =
    "study_id, job_id, snapshot, target_load, plate_height, plate_force, step, pairs, diameters, "
    "generations";

Result<NetworkRow> read_network(const Statement& s) {
  NetworkRow row;
  row.study_id = s.text(0);
  row.job_id = s.text(1);
  row.index = static_cast<int>(s.integer(2));
  row.target_load = s.real(3);
  row.plate_height = s.real(4);
  row.plate_force = s.real(5);
  row.step = s.integer(6);
  Result<std::vector<double>> pairs = decode_doubles(s.blob(7), "network pairs");
  Result<std::vector<double>> diameters = decode_doubles(s.blob(8), "network diameters");
  Result<std::vector<double>> generations = decode_doubles(s.blob(9), "network generations");
  if (!pairs.ok())
    return pairs.error();
  if (!diameters.ok())
    return diameters.error();
  if (!generations.ok())
    return generations.error();
  row.pairs = std::move(pairs).value();
  row.diameters = std::move(diameters).value();
  row.generations = std::move(generations).value();
  return row;
}

Status Store::save_network(NetworkRow row) {
  if (row.pairs.size() % 6 != 0 || row.diameters.size() != row.generations.size()) {
    return invalid("network snapshot " + std::to_string(row.index) + " of " +
                   job_name(row.study_id, row.job_id) +
                   " is malformed: pairs must hold 6 numbers each and every grain a diameter and "
                   "a generation");
  }
  const std::string pairs = encode_doubles(row.pairs);
  const std::string diameters = encode_doubles(row.diameters);
  const std::string generations = encode_doubles(row.generations);
  const std::string sql = std::string("INSERT OR REPLACE INTO network_snapshots (") +
                          kNetworkColumns + ") VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)";
  return impl_->write([&](Connection& c) -> Status {
    return insert_below_job(c, row.study_id, row.job_id, sql.c_str(), [&](Statement& ins) {
      ins.bind_text(1, row.study_id)
          .bind_text(2, row.job_id)
          .bind_int(3, row.index)
          .bind_real(4, row.target_load)
          .bind_real(5, row.plate_height)
          .bind_real(6, row.plate_force)
          .bind_int(7, row.step)
          .bind_blob(8, pairs)
          .bind_blob(9, diameters)
          .bind_blob(10, generations);
    });
  });
}

Result<std::vector<NetworkRow>> Store::networks(const std::string& study_id,
                                                const std::string& job_id) {
  return impl_->read<std::vector<NetworkRow>>([&](Connection& c) {
    return or_missing_job(
        c,
        collect<NetworkRow>(
            c,
            std::string("SELECT ") + kNetworkColumns +
                " FROM network_snapshots WHERE study_id = ?1 AND job_id = ?2 ORDER BY snapshot",
            [&](Statement& s) { s.bind_text(1, study_id).bind_text(2, job_id); }, read_network),
        study_id, job_id);
  });
}

Status Store::save_vtk_snapshot(VtkSnapshotRow row) {
  return impl_->write([&](Connection& c) -> Status {
    return insert_below_job(
        c, row.study_id, row.job_id,
        "INSERT OR REPLACE INTO vtk_snapshots (study_id, job_id, snapshot, step, time, grains, "
        "contacts) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
        [&](Statement& ins) {
          ins.bind_text(1, row.study_id)
              .bind_text(2, row.job_id)
              .bind_int(3, row.index)
              .bind_int(4, row.step)
              .bind_real(5, row.time)
              .bind_text(6, row.grains_vtp)
              .bind_text(7, row.contacts_vtp);
        });
  });
}

Result<std::vector<VtkSnapshotRow>> Store::vtk_snapshot_index(const std::string& study_id,
                                                              const std::string& job_id) {
  return impl_->read<std::vector<VtkSnapshotRow>>([&](Connection& c) {
    return or_missing_job(
        c,
        collect<VtkSnapshotRow>(
            c,
            "SELECT snapshot, step, time FROM vtk_snapshots WHERE study_id = ?1 AND job_id = ?2 "
            "ORDER BY snapshot",
            [&](Statement& s) { s.bind_text(1, study_id).bind_text(2, job_id); },
            [&](const Statement& s) {
              VtkSnapshotRow row;
              row.study_id = study_id;
              row.job_id = job_id;
              row.index = static_cast<int>(s.integer(0));
              row.step = s.integer(1);
              row.time = s.real(2);
              return row;
            }),
        study_id, job_id);
  });
}

Result<std::vector<NetworkRow>> Store::study_networks(const std::string& study_id) {
  return impl_->read<std::vector<NetworkRow>>([&](Connection& c) {
    return or_missing_study(
        c,
        collect<NetworkRow>(
            c,
            "SELECT n.study_id, n.job_id, n.snapshot, n.target_load, n.plate_height, "
            "n.plate_force, n.step, n.pairs, n.diameters, n.generations FROM network_snapshots n "
            "JOIN jobs j ON j.study_id = n.study_id AND j.id = n.job_id WHERE n.study_id = ?1 "
            "ORDER BY j.ordinal, n.snapshot",
            [&](Statement& s) { s.bind_text(1, study_id); }, read_network),
        study_id);
  });
}

Result<VtkSnapshotRow> Store::vtk_snapshot(const std::string& study_id, const std::string& job_id,
                                           int index) {
  return impl_->read<VtkSnapshotRow>([&](Connection& c) -> Result<VtkSnapshotRow> {
    Result<std::vector<VtkSnapshotRow>> rows = collect<VtkSnapshotRow>(
        c,
        "SELECT step, time, grains, contacts FROM vtk_snapshots WHERE study_id = ?1 AND "
        "job_id = ?2 AND snapshot = ?3",
        [&](Statement& s) { s.bind_text(1, study_id).bind_text(2, job_id).bind_int(3, index); },
        [&](const Statement& s) {
          return VtkSnapshotRow{study_id,  job_id,    index,    s.integer(0),
                                s.real(1), s.text(2), s.text(3)};
        });
    if (!rows.ok()) {
      return rows.error();
    }
    if (rows->empty()) {
      return Error{ErrorCode::kNotFound,
                   "no snapshot " + std::to_string(index) + " of " + job_name(study_id, job_id)};
    }
    return std::move(rows->front());
  });
}

Status Store::save_fragments(const std::string& study_id, const std::string& job_id,
                             std::vector<FragmentRow> rows) {
  constexpr auto kMaxId = static_cast<uint64_t>(std::numeric_limits<int64_t>::max());
  for (const FragmentRow& f : rows) {
    if (f.id > kMaxId) {
      return invalid("fragment id " + std::to_string(f.id) + " of " + job_name(study_id, job_id) +
                     " exceeds 2^63 - 1");
    }
  }
  return impl_->write([&](Connection& c) -> Status {
    if (Status s = require_job(c, study_id, job_id); !s) {
      return s;
    }
    Result<Statement> del = c.prepare("DELETE FROM fragments WHERE study_id = ?1 AND job_id = ?2");
    if (!del.ok()) {
      return del.error();
    }
    del->bind_text(1, study_id).bind_text(2, job_id);
    if (Status s = del->run(); !s) {
      return s;
    }
    Result<Statement> ins = c.prepare(
        "INSERT INTO fragments (study_id, job_id, id, parent, generation, birth_step, birth_u_z, "
        "birth_load, volume, diameter, death_step, death) "
        "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)");
    if (!ins.ok()) {
      return ins.error();
    }
    for (const FragmentRow& f : rows) {
      ins->bind_text(1, study_id)
          .bind_text(2, job_id)
          .bind_int(3, to_i64(f.id))
          .bind_int(4, to_i64(f.parent))
          .bind_int(5, f.generation)
          .bind_int(6, f.birth_step)
          .bind_real(7, f.birth_u_z)
          .bind_real(8, f.birth_load)
          .bind_real(9, f.volume)
          .bind_real(10, f.diameter)
          .bind_int(11, f.death_step)
          .bind_text(12, f.death);
      if (Status s = ins->run(); !s) {
        return s;
      }
    }
    return Status::Ok();
  });
}

Result<std::vector<FragmentRow>> Store::fragments(const std::string& study_id,
                                                  const std::string& job_id, uint64_t after_id,
                                                  int limit) {
  if (Status s = check_limit(limit, "limit"); !s) {
    return s.error();
  }
  constexpr auto kMaxId = static_cast<uint64_t>(std::numeric_limits<int64_t>::max());
  const int64_t after = after_id >= kMaxId ? std::numeric_limits<int64_t>::max() : to_i64(after_id);
  return impl_->read<std::vector<FragmentRow>>([&](Connection& c) {
    return or_missing_job(
        c,
        collect<FragmentRow>(
            c,
            "SELECT id, parent, generation, birth_step, birth_u_z, birth_load, volume, diameter, "
            "death_step, death FROM fragments WHERE study_id = ?1 AND job_id = ?2 AND id > ?3 "
            "ORDER BY id LIMIT ?4",
            [&](Statement& s) {
              s.bind_text(1, study_id).bind_text(2, job_id).bind_int(3, after).bind_int(4, limit);
            },
            [](const Statement& s) {
              FragmentRow f;
              f.id = to_u64(s.integer(0));
              f.parent = to_u64(s.integer(1));
              f.generation = static_cast<int>(s.integer(2));
              f.birth_step = s.integer(3);
              f.birth_u_z = s.real(4);
              f.birth_load = s.real(5);
              f.volume = s.real(6);
              f.diameter = s.real(7);
              f.death_step = s.integer(8);
              f.death = s.text(9);
              return f;
            }),
        study_id, job_id);
  });
}

Status Store::save_checkpoint(const std::string& study_id, const std::string& job_id, int64_t step,
                              std::vector<uint8_t> bytes) {
  const int64_t now = now_ms();
  return impl_->write([&](Connection& c) -> Status {
    if (Status s = require_job(c, study_id, job_id); !s) {
      return s;
    }
    Result<Statement> ins = c.prepare(
        "INSERT OR REPLACE INTO checkpoints (study_id, job_id, step, bytes, save_time_ms) "
        "VALUES (?1, ?2, ?3, ?4, ?5)");
    if (!ins.ok()) {
      return ins.error();
    }
    ins->bind_text(1, study_id)
        .bind_text(2, job_id)
        .bind_int(3, step)
        .bind_blob(4, bytes.data(), bytes.size())
        .bind_int(5, now);
    return ins->run();
  });
}

Result<std::optional<Checkpoint>> Store::load_checkpoint(const std::string& study_id,
                                                         const std::string& job_id) {
  using Out = std::optional<Checkpoint>;
  return impl_->read<Out>([&](Connection& c) -> Result<Out> {
    if (Status s = require_job(c, study_id, job_id); !s) {
      return s.error();
    }
    Result<Statement> q =
        c.prepare("SELECT step, bytes FROM checkpoints WHERE study_id = ?1 AND job_id = ?2");
    if (!q.ok()) {
      return q.error();
    }
    q->bind_text(1, study_id).bind_text(2, job_id);
    Result<bool> row = q->step();
    if (!row.ok()) {
      return row.error();
    }
    if (!*row) {
      return Out();
    }
    Checkpoint cp;
    cp.step = q->integer(0);
    const std::string_view bytes = q->blob(1);
    cp.bytes.assign(reinterpret_cast<const uint8_t*>(bytes.data()),
                    reinterpret_cast<const uint8_t*>(bytes.data()) + bytes.size());
    return Out(std::move(cp));
  });
}

}  // namespace crush::storage
