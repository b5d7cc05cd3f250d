#include "crush/dynamics/thread_team.h"

#include <cassert>
#include <chrono>

namespace crush::dynamics {
namespace {

constexpr std::chrono::microseconds kSpinTime{50};  // of polling before a member sleeps

}  // namespace

ThreadTeam::ThreadTeam(int size) : size_(size) {
  assert(size >= 1);
  for (int member = 1; member < size; ++member)
    workers_.emplace_back([this, member] { work(member); });
}

ThreadTeam::~ThreadTeam() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  for (std::thread& worker : workers_)
    worker.join();
}

void ThreadTeam::run(const std::function<void(int)>& task) {
  if (size_ == 1) {
    task(0);
    return;
  }
  {
    std::lock_guard lock(mutex_);
    task_ = &task;
    running_ = size_ - 1;
    ++generation_;
  }
  wake_.notify_all();
  task(0);
  std::unique_lock lock(mutex_);
  finished_.wait(lock, [this] { return running_ == 0; });
  task_ = nullptr;
}

void ThreadTeam::work(int member) {
  std::uint64_t seen = 0;
  for (;;) {
    const std::function<void(int)>* task = nullptr;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return stopping_ || generation_ != seen; });
      if (stopping_)
        return;
      seen = generation_;
      task = task_;
    }
    (*task)(member);
    {
      std::lock_guard lock(mutex_);
      --running_;
    }
    finished_.notify_one();
  }
}

void ThreadTeam::barrier() {
  if (size_ == 1)
    return;
  const std::uint64_t phase = barrier_phase_.load(std::memory_order_acquire);
  if (arrived_.fetch_add(1, std::memory_order_acq_rel) + 1 == size_) {
    arrived_.store(0, std::memory_order_relaxed);
    barrier_phase_.store(phase + 1, std::memory_order_release);
    barrier_phase_.notify_all();
    return;
  }
  // Spin for a while (the members of a balanced sweep arrive within microseconds of each
  // other), then sleep on the phase word, so that a member whose partner has lost its core (more
  // threads than cores) does not burn the core that partner needs.
  const auto give_up = std::chrono::steady_clock::now() + kSpinTime;
  for (int spin = 1;; ++spin) {
    if (barrier_phase_.load(std::memory_order_acquire) != phase)
      return;
    if (spin % 256 == 0 && std::chrono::steady_clock::now() > give_up)
      break;
  }
  while (barrier_phase_.load(std::memory_order_acquire) == phase)
    barrier_phase_.wait(phase, std::memory_order_acquire);
}

}  // namespace crush::dynamics
