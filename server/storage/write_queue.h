// The write queue and the reader pool behind Store, private to the store (store.h describes
// both: "One writer thread" and "Readers"). Store::Impl owns the only writing connection and
// the thread that drains the queue into group-committed transactions, and leases reader
// connections to calling threads for one read transaction each.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "crush/common/result.h"
#include "storage/sqlite_db.h"
#include "storage/store.h"

namespace crush::storage {

namespace detail {

struct WriteTask {
  std::function<Status(sql::Connection&)> apply;
  std::promise<Status> done;
  Status status;
};

}  // namespace detail

class Store::Impl {
 public:
  explicit Impl(std::unique_ptr<sql::Connection> writer);
  ~Impl() { close(); }

  // Queues a write and blocks until it is committed (or failed). apply runs on the writer
  // thread inside a transaction and may run twice (retry after a failed COMMIT), so it must
  // (re)set its outputs on every run.
  Status write(std::function<Status(sql::Connection&)> apply);

  // Runs fn(connection) -> Result<T> on a leased reader inside one read transaction.
  template <typename T, typename Fn>
  Result<T> read(Fn&& fn) {
    Result<std::unique_ptr<sql::Connection>> leased = acquire();
    if (!leased.ok()) {
      return leased.error();
    }
    std::unique_ptr<sql::Connection> c = std::move(leased).value();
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
      // The read's outcome is already in `result`; a failed ROLLBACK of a read transaction
      // loses nothing, and the connection is not reused after a failure of its own.
      (void)c->exec_cached("ROLLBACK");
    }
    release(std::move(c));
    return result;
  }

  void close();
  StoreStats stats() const;
  const std::string& path() const { return path_; }

 private:
  Error closed_error() const;
  Result<std::unique_ptr<sql::Connection>> acquire();
  void release(std::unique_ptr<sql::Connection> c);
  void writer_loop();
  Status apply_one(detail::WriteTask& task);
  // One transaction over tasks, each in its own savepoint. Sets each task's status; returns the
  // transaction's outcome (BEGIN/COMMIT or a failure that aborted the whole transaction).
  Status run_transaction(const std::vector<detail::WriteTask*>& tasks);
  void run_batch(std::vector<std::unique_ptr<detail::WriteTask>>& batch);

  std::string path_;
  std::unique_ptr<sql::Connection> writer_;  // used only by thread_ once it runs
  std::thread thread_;

  std::mutex close_mu_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::unique_ptr<detail::WriteTask>> queue_;
  bool stopping_ = false;

  std::mutex pool_mu_;
  std::vector<std::unique_ptr<sql::Connection>> idle_;
  bool pool_closed_ = false;

  std::atomic<uint64_t> write_calls_{0};
  std::atomic<uint64_t> transactions_{0};
  std::atomic<uint64_t> largest_batch_{0};
  mutable std::mutex latency_mu_;
  uint64_t writes_completed_ = 0;
  double write_seconds_ = 0.0;
};

}  // namespace crush::storage
