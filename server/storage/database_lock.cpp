#include "storage/database_lock.h"

#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

namespace crush::storage {
namespace {

std::string read_holder(int fd) {
  std::string text(512, '\0');
  const ssize_t n = pread(fd, text.data(), text.size(), 0);
  text.resize(n > 0 ? static_cast<std::size_t>(n) : 0);
  while (!text.empty() && (text.back() == '\n' || text.back() == '\0'))
    text.pop_back();
  return text.empty() ? "a process that has not written its name yet" : text;
}

}  // namespace

std::string DatabaseLock::this_process(const std::string& program) {
  char host[256] = {};
  gethostname(host, sizeof host - 1);
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm utc{};
  gmtime_r(&now, &utc);
  char since[32] = {};
  std::strftime(since, sizeof since, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return program + " pid " + std::to_string(getpid()) + " on " + host + " since " + since;
}

Result<std::unique_ptr<DatabaseLock>> DatabaseLock::acquire(const std::string& database_path,
                                                            const std::string& holder) {
  const std::string path = database_path + ".lock";
  const int fd = open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) {
    return Error{ErrorCode::kFailedPrecondition,
                 "cannot open the lock file " + path + ": " + std::strerror(errno)};
  }
  if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int error = errno;
    const std::string current = read_holder(fd);
    close(fd);
    if (error == EWOULDBLOCK) {
      return Error{ErrorCode::kFailedPrecondition,
                   "database " + database_path + " is in use by another server: " + current +
                       " holds " + path + "; stop it first (one server per database)"};
    }
    return Error{ErrorCode::kFailedPrecondition,
                 "cannot lock " + path + ": " + std::strerror(error)};
  }
  const std::string line = holder + "\n";
  if (ftruncate(fd, 0) != 0 || pwrite(fd, line.data(), line.size(), 0) < 0) {
    const int error = errno;
    close(fd);
    return Error{ErrorCode::kFailedPrecondition,
                 "cannot write the holder into " + path + ": " + std::strerror(error)};
  }
  return std::unique_ptr<DatabaseLock>(new DatabaseLock(fd, path));
}

DatabaseLock::~DatabaseLock() {
  close(fd_);  // drops the flock; the file and its last holder's line stay
}

}  // namespace crush::storage
