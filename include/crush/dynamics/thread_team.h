// A fixed team of threads for the parallel contact sweep (nsgs.h). The caller is member 0 and
// size - 1 workers wait, blocked, between parallel regions; inside a region the members meet
// at barriers that spin briefly, since a sweep between two barriers lasts microseconds, and
// then sleep on the phase word (std::atomic::wait) rather than burn a core another member
// needs. One region runs at a time; a team is used by one solver at a time.
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace crush::dynamics {

class ThreadTeam {
 public:
  explicit ThreadTeam(int size);  // size >= 1
  ~ThreadTeam();
  ThreadTeam(const ThreadTeam&) = delete;
  ThreadTeam& operator=(const ThreadTeam&) = delete;

  int size() const { return size_; }
  // Runs task(member) on every member, the caller as member 0; returns when all have finished.
  void run(const std::function<void(int member)>& task);
  // Inside a task: returns once every member has called it.
  void barrier();

 private:
  void work(int member);

  int size_;
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable finished_;
  const std::function<void(int)>* task_ = nullptr;
  std::uint64_t generation_ = 0;  // regions started (under mutex_)
  int running_ = 0;               // workers still in the current region (under mutex_)
  bool stopping_ = false;
  std::atomic<int> arrived_{0};
  std::atomic<std::uint64_t> barrier_phase_{0};
};

}  // namespace crush::dynamics
