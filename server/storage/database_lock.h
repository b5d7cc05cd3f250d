// One server per database file. A crushd that serves a store holds an exclusive advisory lock
// (flock) on the side file "<database>.lock" for as long as it runs, and writes into it who it
// is: its pid, host and start time. A second crushd on the same file fails to take the lock and
// refuses to start, with the holder's line in its message, instead of running the first one's
// jobs a second time. The kernel drops the lock when the holder exits however it exits (kill -9
// included), so a stale lock file never blocks a restart: the file stays, the lock does not.
// flock works across hosts on NFS (Linux maps it to NFS byte-range locks), not on every
// network file system; docs/cluster.md says where the database should live.
#pragma once

#include <memory>
#include <string>

#include "crush/common/result.h"

namespace crush::storage {

class DatabaseLock {
 public:
  // Takes the lock of `database_path` for `holder` (one line, e.g. "crushd serve pid 12 on
  // node1 since 2025-01-01T10:00:00Z"). kFailedPrecondition naming the lock file and the
  // current holder if another process (or another DatabaseLock of this one) holds it.
  static Result<std::unique_ptr<DatabaseLock>> acquire(const std::string& database_path,
                                                       const std::string& holder);
  // "pid <pid> on <host> since <UTC time>": how a process names itself as a holder.
  static std::string this_process(const std::string& program);
  ~DatabaseLock();  // releases the lock
  DatabaseLock(const DatabaseLock&) = delete;
  DatabaseLock& operator=(const DatabaseLock&) = delete;

  const std::string& path() const { return path_; }

 private:
  DatabaseLock(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}
  int fd_;
  std::string path_;
};

}  // namespace crush::storage
