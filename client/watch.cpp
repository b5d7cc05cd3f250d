#include "client/watch.h"

#include <algorithm>
#include <cmath>
#include <ostream>
#include <sstream>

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
      line << "sample step=" << s.step() << " time_s=" << number(s.time())
           << " u_z_m=" << number(s.plate_displacement()) << " h_m=" << number(s.plate_height())
           << " force_N=" << number(s.plate_force())
           << " fracture_area_m2=" << number(s.fracture_area()) << " fragments=" << s.fragments()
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

ProgressDisplay::ProgressDisplay(std::ostream& err, int job_count, int width)
    : err_(err), job_count_(job_count), width_(width) {}

void ProgressDisplay::on_event(const v1::Event& event) {
  JobProgress& job = jobs_[event.job()];
  bool permanent = false;
  std::string permanent_line;
  switch (event.payload_case()) {
    case v1::Event::kState:
      job.state = event.state();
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
  if (permanent)
    err_ << "\r\033[K" << permanent_line << '\n';
  redraw();
}

std::string ProgressDisplay::line() const {
  int done = 0;
  for (const auto& [name, job] : jobs_)
    done += is_final(job.state) ? 1 : 0;
  std::ostringstream text;
  text << '[' << done << '/' << std::max(job_count_, static_cast<int>(jobs_.size())) << " done]";
  bool first = true;
  for (const auto& [name, job] : jobs_) {
    if (is_final(job.state) || !job.has_sample)
      continue;
    const v1::SeriesSample& s = job.sample;
    text << (first ? " " : " | ") << short_job_id(name) << ": F " << number(s.plate_force() / 1e3)
         << " kN  A " << number(s.fracture_area() * 1e4) << " cm^2  " << s.fragments()
         << " fragments  " << std::llround(s.steps_per_second()) << " steps/s";
    first = false;
  }
  return text.str();
}

void ProgressDisplay::redraw() {
  std::string text = line();
  if (width_ > 1 && text.size() > static_cast<std::size_t>(width_ - 1))
    text.resize(static_cast<std::size_t>(width_ - 1));
  err_ << "\r\033[K" << text << std::flush;
}

void ProgressDisplay::finish() {
  err_ << "\r\033[K" << std::flush;
}

}  // namespace crush::client
