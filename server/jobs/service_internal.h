// Small helpers shared by the files of JobService (job_service.h), private to them.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

#include "storage/store.h"

namespace crush::jobs::detail {

inline std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Steady-clock seconds, for durations.
inline double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

inline bool is_final(storage::JobState state) {
  return state == storage::JobState::kSucceeded || state == storage::JobState::kFailed ||
         state == storage::JobState::kCancelled;
}

// "studies/{s}/jobs/{j}", the job's API name, as events, logs and messages name it.
inline std::string job_label(const std::string& study_id, const std::string& job_id) {
  return "studies/" + study_id + "/jobs/" + job_id;
}

// A caller's name as echoed in an error: at most 64 characters, so a huge name cannot make
// the reply exceed the metadata limit.
std::string shown(const std::string& name);

// `digits` random hex digits, always that many (a leading zero digit made 1 id in 16 shorter).
std::string random_hex(int digits);
inline std::string new_lease_id() {
  return random_hex(15);
}

}  // namespace crush::jobs::detail
