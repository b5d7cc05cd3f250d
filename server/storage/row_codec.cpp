#include "storage/row_codec.h"

#include <algorithm>
#include <bit>
#include <chrono>
#include <utility>

namespace crush::storage::detail {

using sql::Statement;

int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string encode_doubles(const std::vector<double>& values) {
  std::string bytes(values.size() * 8, '\0');
  for (size_t i = 0; i < values.size(); ++i) {
    const auto bits = std::bit_cast<uint64_t>(values[i]);
    for (size_t b = 0; b < 8; ++b) {
      bytes[8 * i + b] = static_cast<char>((bits >> (8 * b)) & 0xffu);
    }
  }
  return bytes;
}

Result<std::vector<double>> decode_doubles(std::string_view bytes, const char* what) {
  if (bytes.size() % 8 != 0) {
    return Error::internal(std::string("corrupt ") + what + ": " + std::to_string(bytes.size()) +
                           " bytes is not a whole number of doubles");
  }
  std::vector<double> values(bytes.size() / 8);
  for (size_t i = 0; i < values.size(); ++i) {
    uint64_t bits = 0;
    for (size_t b = 0; b < 8; ++b) {
      bits |= static_cast<uint64_t>(static_cast<unsigned char>(bytes[8 * i + b])) << (8 * b);
    }
    values[i] = std::bit_cast<double>(bits);
  }
  return values;
}

bool valid_state(JobState s) {
  const int v = static_cast<int>(s);
  return v >= 1 && v <= 6;
}

Error not_found(const std::string& what) {
  return Error{ErrorCode::kNotFound, what};
}
Error invalid(const std::string& what) {
  return Error::invalid_argument(what);
}

std::string job_name(const std::string& study_id, const std::string& job_id) {
  return "job '" + job_id + "' of study '" + study_id + "'";
}

Status check_limit(int limit, const char* what) {
  if (limit <= 0) {
    return invalid(std::string(what) + " must be positive, got " + std::to_string(limit));
  }
  return Status::Ok();
}

std::string prefixed(const char* columns, const char* table_alias) {
  std::string out = table_alias;
  for (const char* c = columns; *c != '\0'; ++c) {
    out += *c;
    if (*c == ' ')
      out += table_alias;
  }
  return out;
}

const char* const kStudyColumns =
    "id, scene_json, coalesce(request_id, ''), sweep_field, sweep_values, create_time_ms, "
    "update_time_ms, last_sequence";

Result<StudyRow> read_study(const Statement& s) {
  StudyRow row;
  row.id = s.text(0);
  row.scene_json = s.text(1);
  row.request_id = s.text(2);
  row.sweep_field = s.text(3);
  Result<std::vector<double>> sweep = decode_doubles(s.blob(4), "sweep values");
  if (!sweep.ok()) {
    return sweep.error();
  }
  row.sweep_values = std::move(sweep).value();
  row.create_time_ms = s.integer(5);
  row.update_time_ms = s.integer(6);
  row.last_sequence = s.integer(7);
  return row;
}

const char* const kJobColumns =
    "study_id, id, seed, sweep_value, state, error, progress, step, stop_reason, create_time_ms, "
    "update_time_ms, warnings, sweep_cap_steps";

std::string join_lines(const std::vector<std::string>& lines) {
  std::string text;
  for (const std::string& line : lines)
    text += (text.empty() ? "" : "\n") + line;
  return text;
}

namespace {

std::vector<std::string> split_lines(const std::string& text) {
  std::vector<std::string> lines;
  for (size_t begin = 0; begin < text.size();) {
    const size_t end = std::min(text.find('\n', begin), text.size());
    lines.push_back(text.substr(begin, end - begin));
    begin = end + 1;
  }
  return lines;
}

}  // namespace

JobRow read_job(const Statement& s) {
  JobRow row;
  row.study_id = s.text(0);
  row.id = s.text(1);
  row.seed = to_u64(s.integer(2));
  row.sweep_value = s.real(3);
  row.state = static_cast<JobState>(s.integer(4));
  row.error = s.text(5);
  row.progress = s.real(6);
  row.step = s.integer(7);
  row.stop_reason = s.text(8);
  row.create_time_ms = s.integer(9);
  row.update_time_ms = s.integer(10);
  row.warnings = split_lines(s.text(11));
  row.sweep_cap_steps = s.integer(12);
  return row;
}

const char* const kEventColumns = "study_id, sequence, job_id, time_ms, kind, payload";

EventRow read_event(const Statement& s) {
  EventRow row;
  row.study_id = s.text(0);
  row.sequence = s.integer(1);
  row.job_id = s.text(2);
  row.time_ms = s.integer(3);
  row.kind = static_cast<int>(s.integer(4));
  row.payload = std::string(s.blob(5));
  return row;
}

const char* const kPsdColumns =
    "study_id, job_id, snapshot, trigger, target, plate_height, plate_force, diameters, volumes, "
    "step";

Result<PsdRow> read_psd(const Statement& s) {
  PsdRow row;
  row.study_id = s.text(0);
  row.job_id = s.text(1);
  row.index = static_cast<int>(s.integer(2));
  row.trigger = s.text(3);
  row.target = s.real(4);
  row.plate_height = s.real(5);
  row.plate_force = s.real(6);
  Result<std::vector<double>> d = decode_doubles(s.blob(7), "PSD diameters");
  if (!d.ok()) {
    return d.error();
  }
  Result<std::vector<double>> v = decode_doubles(s.blob(8), "PSD volumes");
  if (!v.ok()) {
    return v.error();
  }
  row.diameters = std::move(d).value();
  row.volumes = std::move(v).value();
  row.step = s.integer(9);
  return row;
}

const char* const kLeaseColumns =
    "j.study_id, j.id, j.lease_id, j.lease_holder, j.lease_remote, j.lease_expiry_ms, "
    "j.lease_count";

JobLease read_lease(const Statement& s) {
  JobLease lease;
  lease.study_id = s.text(0);
  lease.job_id = s.text(1);
  lease.lease_id = s.text(2);
  lease.holder = s.text(3);
  lease.remote = s.integer(4) != 0;
  lease.expiry_ms = s.integer(5);
  lease.count = s.integer(6);
  return lease;
}

const char* const kSeriesColumns =
    "study_id, job_id, step, time, plate_displacement, plate_height, plate_force, "
    "plate_force_peak, fracture_area, fragments, kinetic_energy, sweeps, residual, "
    "steps_per_second, phase, progress, inertial_number, stop_reason, applied_load";

SeriesRow read_series(const Statement& s) {
  SeriesRow r;
  r.study_id = s.text(0);
  r.job_id = s.text(1);
  r.step = s.integer(2);
  r.time = s.real(3);
  r.plate_displacement = s.real(4);
  r.plate_height = s.real(5);
  r.plate_force = s.real(6);
  r.plate_force_peak = s.real(7);
  r.fracture_area = s.real(8);
  r.fragments = s.integer(9);
  r.kinetic_energy = s.real(10);
  r.sweeps = s.integer(11);
  r.residual = s.real(12);
  r.steps_per_second = s.real(13);
  r.phase = static_cast<int>(s.integer(14));
  r.progress = s.real(15);
  r.inertial_number = s.real(16);
  r.stop_reason = s.text(17);
  r.applied_load = s.real(18);
  return r;
}

void bind_series(Statement& s, const SeriesRow& r) {
  s.bind_text(1, r.study_id)
      .bind_text(2, r.job_id)
      .bind_int(3, r.step)
      .bind_real(4, r.time)
      .bind_real(5, r.plate_displacement)
      .bind_real(6, r.plate_height)
      .bind_real(7, r.plate_force)
      .bind_real(8, r.plate_force_peak)
      .bind_real(9, r.fracture_area)
      .bind_int(10, r.fragments)
      .bind_real(11, r.kinetic_energy)
      .bind_int(12, r.sweeps)
      .bind_real(13, r.residual)
      .bind_real(14, r.steps_per_second)
      .bind_int(15, r.phase)
      .bind_real(16, r.progress)
      .bind_real(17, r.inertial_number)
      .bind_text(18, r.stop_reason)
      .bind_real(19, r.applied_load);
}

const char* const kNetworkColumns =
    "study_id, job_id, snapshot, target_load, plate_height, plate_force, step, pairs, diameters, "
    "generations";

Result<NetworkRow> read_network(const Statement& s) {
  NetworkRow row;
  row.study_id = s.text(0);
  row.job_id = s.text(1);
  row.index = static_cast<int>(s.integer(2));
  row.target_load = s.real(3);
  row.plate_height = s.real(4);
  row.plate_force = s.real(5);
  row.step = s.integer(6);
  Result<std::vector<double>> pairs = decode_doubles(s.blob(7), "network pairs");
  Result<std::vector<double>> diameters = decode_doubles(s.blob(8), "network diameters");
  Result<std::vector<double>> generations = decode_doubles(s.blob(9), "network generations");
  if (!pairs.ok())
    return pairs.error();
  if (!diameters.ok())
    return diameters.error();
  if (!generations.ok())
    return generations.error();
  row.pairs = std::move(pairs).value();
  row.diameters = std::move(diameters).value();
  row.generations = std::move(generations).value();
  return row;
}

const char* const kFragmentColumns =
    "id, parent, generation, birth_step, birth_u_z, birth_load, volume, diameter, death_step, "
    "death";

FragmentRow read_fragment(const Statement& s) {
  FragmentRow f;
  f.id = to_u64(s.integer(0));
  f.parent = to_u64(s.integer(1));
  f.generation = static_cast<int>(s.integer(2));
  f.birth_step = s.integer(3);
  f.birth_u_z = s.real(4);
  f.birth_load = s.real(5);
  f.volume = s.real(6);
  f.diameter = s.real(7);
  f.death_step = s.integer(8);
  f.death = s.text(9);
  return f;
}

void bind_fragment(Statement& s, const std::string& study_id, const std::string& job_id,
                   const FragmentRow& f) {
  s.bind_text(1, study_id)
      .bind_text(2, job_id)
      .bind_int(3, to_i64(f.id))
      .bind_int(4, to_i64(f.parent))
      .bind_int(5, f.generation)
      .bind_int(6, f.birth_step)
      .bind_real(7, f.birth_u_z)
      .bind_real(8, f.birth_load)
      .bind_real(9, f.volume)
      .bind_real(10, f.diameter)
      .bind_int(11, f.death_step)
      .bind_text(12, f.death);
}

}  // namespace crush::storage::detail
