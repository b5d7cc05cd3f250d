// What `crush watch` shows of an event stream: one line per event (stdout, for logs and
// scripts), or, on a terminal, one progress line on stderr redrawn in place, with a permanent
// line whenever a job ends or reports an error.
#pragma once

#include <iosfwd>
#include <map>
#include <string>

#include "crush/v1/crush_service.pb.h"

namespace crush::client {

// e.g. "17 studies/a/jobs/0 sample step=2000 time_s=0.1 u_z_m=0.0012 force_N=1520 ..."
std::string event_line(const crush::v1::Event& event);

// The latest of each job, in job-name order.
class ProgressDisplay {
 public:
  // width: terminal columns; the line is cut to width - 1.
  ProgressDisplay(std::ostream& err, int job_count, int width);

  void on_event(const crush::v1::Event& event);
  // Clears the progress line.
  void finish();

  // "[1/4 done] 0: F 12.3 kN  A 4.56 cm^2  12 fragments  1520 steps/s | 1: ..." (uncut).
  std::string line() const;

 private:
  struct JobProgress {
    crush::v1::JobState state = crush::v1::QUEUED;
    crush::v1::SeriesSample sample;
    bool has_sample = false;
  };

  void redraw();

  std::ostream& err_;
  int job_count_;
  int width_;
  std::map<std::string, JobProgress> jobs_;
};

bool is_final(crush::v1::JobState state);

}  // namespace crush::client
