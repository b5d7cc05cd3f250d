// The signals that stop a crushd process (SIGTERM from systemd or Slurm's scancel, SIGINT from a
// terminal), blocked in every thread so that one thread takes them with sigwait, never a
// handler. Call before starting any thread: threads inherit the mask.
#pragma once

#include <csignal>
#include <pthread.h>

namespace crush::server {

inline sigset_t block_stop_signals() {
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  return signals;
}

}  // namespace crush::server
