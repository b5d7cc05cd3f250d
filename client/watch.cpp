#include "client/watch.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <sstream>

#include <google/protobuf/util/json_util.h>

#include "client/format.h"

namespace crush::client {
namespace {

namespace v1 = crush::v1;

std::string short_job_id(const std::string& job) {
  const std::size_t slash = job.rfind('/');
  return slash == std::string::npos ? job : job.substr(slash + 1);
}

std::string number(double value) {
  return format_number(value, false);
}

}  // namespace

bool is_final(v1::JobState state) {
  return state == v1::SUCCEEDED || state == v1::FAILED || state == v1::CANCELLED;
}

std::string event_line(const v1::Event& event) {
  std::ostringstream line;
  line << event.sequence() << ' ' << event.job() << ' ';
  switch (event.payload_case()) {
    case v1::Event::kState:
      line << "state " << job_state_name(event.state());
      break;
    case v1::Event::kSample: {
      const v1::SeriesSample& s = event.sample();
      line << "sample step=" << s.step() << " time_s=" << number(s.time());
      if (s.phase() != v1::PHASE_UNSPECIFIED)
        line << " phase=" << v1::Phase_Name(s.phase());
      if (s.has_progress())
        line << " progress=" << number(s.progress());
      if (s.has_plate_displacement())  // absent while preparing: no plate yet
        line << " u_z_m=" << number(s.plate_displacement());
      if (s.has_plate_height())
        line << " h_m=" << number(s.plate_height());
      if (s.has_plate_force())
        line << " force_N=" << number(s.plate_force());
      if (s.has_applied_load())  // force control only
        line << " applied_load_N=" << number(s.applied_load());
      line << " fracture_area_m2=" << number(s.fracture_area()) << " fragments=" << s.fragments()
           << " kinetic_energy_J=" << number(s.kinetic_energy())
           << " steps_per_s=" << number(s.steps_per_second());
      break;
    }
    case v1::Event::kPsd: {
      const v1::PsdSnapshot& p = event.psd();
      line << "psd trigger=" << p.trigger() << " target=" << number(p.target())
           << " step=" << p.step() << " h_m=" << number(p.plate_height())
           << " force_N=" << number(p.plate_force()) << " fragments=" << p.fragments();
      break;
    }
    case v1::Event::kFractureCount:
      line << "fractures count=" << event.fracture_count();
      break;
    case v1::Event::kError:
      line << "error " << event.error();
      break;
    case v1::Event::PAYLOAD_NOT_SET:
      line << "empty";
      break;
  }
  return line.str();
}

std::string event_json(const v1::Event& event) {
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = false;
  std::string json;
  if (!google::protobuf::util::MessageToJsonString(event, &json, options).ok())
    return "{}";
  return json;
}

namespace {

// "1:05" or "1:02:05".
std::string clock_text(double seconds) {
  const auto total = static_cast<long long>(std::llround(std::max(0.0, seconds)));
  char text[32];
  if (total >= 3600) {
    std::snprintf(text, sizeof text, "%lld:%02lld:%02lld", total / 3600, total / 60 % 60,
                  total % 60);
  } else {
    std::snprintf(text, sizeof text, "%lld:%02lld", total / 60, total % 60);
  }
  return text;
}

std::string bar(double fraction, int width) {
  const int filled = static_cast<int>(std::clamp(fraction, 0.0, 1.0) * width);
  return "[" + std::string(static_cast<std::size_t>(filled), '#') +
         std::string(static_cast<std::size_t>(width - filled), '.') + "]";
}

}  // namespace

ProgressDisplay::ProgressDisplay(std::ostream& err, int job_count, int width)
    : err_(err), job_count_(job_count), width_(width) {}

void ProgressDisplay::on_event(const v1::Event& event) {
  JobProgress& job = jobs_[event.job()];
  if (job.first_ms == 0)
    job.first_ms = event.time_unix_ms();
  job.latest_ms = std::max(job.latest_ms, event.time_unix_ms());
  bool permanent = false;
  std::string permanent_line;
  switch (event.payload_case()) {
    case v1::Event::kState:
      job.state = event.state();
      if (job.state == v1::RUNNING)
        job.first_ms = event.time_unix_ms();  // a queued job's clock starts when it runs
      if (is_final(job.state)) {
        permanent = true;
        permanent_line = event.job() + " " + job_state_name(job.state);
      }
      break;
    case v1::Event::kSample:
      job.sample = event.sample();
      job.has_sample = true;
      if (!is_final(job.state))
        job.state = v1::RUNNING;
      break;
    case v1::Event::kError:
      permanent = true;
      permanent_line = event.job() + " error: " + event.error();
      break;
    default:
      break;
  }
  if (permanent) {
    clear_block();
    err_ << permanent_line << '\n';
  }
  redraw();
}

std::vector<std::string> ProgressDisplay::lines() const {
  int done = 0;
  for (const auto& [name, job] : jobs_)
    done += is_final(job.state) ? 1 : 0;
  std::vector<std::string> lines;
  lines.push_back("[" + std::to_string(done) + "/" +
                  std::to_string(std::max(job_count_, static_cast<int>(jobs_.size()))) + " done]");
  for (const auto& [name, job] : jobs_) {
    if (is_final(job.state) || !job.has_sample)
      continue;
    const v1::SeriesSample& s = job.sample;
    const double elapsed = static_cast<double>(job.latest_ms - job.first_ms) / 1000.0;
    const double progress = s.progress();
    std::ostringstream text;
    text << short_job_id(name) << "  ";
    if (s.phase() == v1::PREPARATION) {
      text << "preparing  " << clock_text(elapsed) << " elapsed";
    } else {
      char percent[16];
      std::snprintf(percent, sizeof percent, "%5.1f%%", 100.0 * progress);
      text << bar(progress, 16) << ' ' << percent << "  " << clock_text(elapsed) << " elapsed  ETA "
           << (progress > 0.0 ? clock_text(elapsed * (1.0 - progress) / progress)
                              : std::string("?"));
    }
    // Under force control the applied F(t), which the stop compares; else the contact-force peak.
    char force[32];
    std::snprintf(force, sizeof force, "%.2f",
                  (s.has_applied_load() ? s.applied_load() : s.plate_force_peak()) / 1e3);
    text << (s.has_applied_load() ? "  F(t) " : "  F ") << force << " kN  " << s.fragments()
         << " fragments";
    lines.push_back(text.str());
  }
  return lines;
}

void ProgressDisplay::clear_block() {
  // Back to the block's first line, then clear to the end of the screen.
  for (int i = 1; i < drawn_lines_; ++i)
    err_ << "\033[A";
  err_ << "\r\033[J";
  drawn_lines_ = 0;
}

void ProgressDisplay::redraw() {
  clear_block();
  const std::vector<std::string> block = lines();
  for (std::size_t i = 0; i < block.size(); ++i) {
    std::string text = block[i];
    if (width_ > 1 && text.size() > static_cast<std::size_t>(width_ - 1))
      text.resize(static_cast<std::size_t>(width_ - 1));
    err_ << (i ? "\n" : "") << text;
  }
  drawn_lines_ = static_cast<int>(block.size());
  err_ << std::flush;
}

void ProgressDisplay::finish() {
  clear_block();
  err_ << std::flush;
}

}  // namespace crush::client
