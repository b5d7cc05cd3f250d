// What `crush watch` shows of an event stream: one line per event (stdout, for logs and
// scripts), or, on a terminal, one progress line on stderr redrawn in place, with a permanent
// line whenever a job ends or reports an error.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <map>
#include <string>
#include <vector>

#include "crush/v1/crush_service.pb.h"

namespace crush::client {

// e.g. "17 studies/a/jobs/0 sample step=2000 time_s=0.1 u_z_m=0.0012 force_N=1520 ..."
std::string event_line(const crush::v1::Event& event);
// The event as one line of protobuf JSON (lowerCamelCase names), for `crush watch --format
// jsonl`.
std::string event_json(const crush::v1::Event& event);

// On a terminal: a block of lines redrawn in place, a header "[1/4 done]" and one progress bar
// per running job, with a permanent line whenever a job ends or reports an error.
class ProgressDisplay {
 public:
  // width: terminal columns; each line is cut to width - 1.
  ProgressDisplay(std::ostream& err, int job_count, int width);

  void on_event(const crush::v1::Event& event);
  // Clears the block.
  void finish();

  // The header, then per running job (uncut), e.g.
  //   "0  [#######.........]  45.0%  0:12 elapsed  ETA 0:15  F 12.30 kN  12 fragments"
  // The percentage is the sample's progress by the stop condition; the elapsed time runs from
  // the job's first event to its latest (event times), the ETA extrapolates it linearly.
  std::vector<std::string> lines() const;

 private:
  struct JobProgress {
    crush::v1::JobState state = crush::v1::QUEUED;
    crush::v1::SeriesSample sample;
    bool has_sample = false;
    std::int64_t first_ms = 0;   // time of the job's first event seen
    std::int64_t latest_ms = 0;  // time of its latest
  };

  void redraw();
  void clear_block();

  std::ostream& err_;
  int job_count_;
  int width_;
  int drawn_lines_ = 0;  // lines of the block on screen
  std::map<std::string, JobProgress> jobs_;
};

bool is_final(crush::v1::JobState state);

}  // namespace crush::client
