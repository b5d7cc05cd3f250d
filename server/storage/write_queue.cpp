#include "storage/write_queue.h"

#include <chrono>
#include <utility>

#include "storage/row_codec.h"
#include "storage/schema.h"

namespace crush::storage {

using detail::WriteTask;
using sql::Connection;

namespace {

constexpr size_t kMaxBatch = 1024;     // calls per transaction at most
constexpr size_t kMaxIdleReaders = 4;  // reader connections kept open between calls

}  // namespace

Store::Impl::Impl(std::unique_ptr<Connection> writer) : writer_(std::move(writer)) {
  path_ = writer_->path();
  thread_ = std::thread([this] { writer_loop(); });
}

Status Store::Impl::write(std::function<Status(Connection&)> apply) {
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

void Store::Impl::close() {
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

StoreStats Store::Impl::stats() const {
  StoreStats s;
  s.write_calls = write_calls_.load();
  s.transactions = transactions_.load();
  s.largest_batch = largest_batch_.load();
  std::lock_guard lock(latency_mu_);
  s.writes_completed = writes_completed_;
  s.write_seconds = write_seconds_;
  return s;
}

Error Store::Impl::closed_error() const {
  return Error{ErrorCode::kFailedPrecondition, "store '" + path_ + "' is closed"};
}

Result<std::unique_ptr<Connection>> Store::Impl::acquire() {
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

void Store::Impl::release(std::unique_ptr<Connection> c) {
  std::lock_guard lock(pool_mu_);
  if (!pool_closed_ && idle_.size() < kMaxIdleReaders) {
    idle_.push_back(std::move(c));
  }
  // otherwise c closes here
}

void Store::Impl::writer_loop() {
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

Status Store::Impl::apply_one(WriteTask& task) {
  try {
    return task.apply(*writer_);
  } catch (const std::exception& e) {
    return Error::internal(std::string("store write failed: ") + e.what());
  }
}

Status Store::Impl::run_transaction(const std::vector<WriteTask*>& tasks) {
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
    // The failure that ends this transaction is `outcome`, reported to every call of it; a
    // ROLLBACK that fails too adds nothing to report (SQLite has then rolled back itself).
    (void)c.exec_cached("ROLLBACK");
  }
  return outcome;
}

void Store::Impl::run_batch(std::vector<std::unique_ptr<WriteTask>>& batch) {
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

// --- Store: opening, closing, stats ---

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

}  // namespace crush::storage
