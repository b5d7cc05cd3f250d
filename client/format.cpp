#include "client/format.h"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <ctime>
#include <ostream>

#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>

#include "client/format_internal.h"

namespace crush::client {
namespace {

namespace v1 = crush::v1;

std::string unsigned_integer(std::uint64_t value) {
  return std::to_string(value);
}

bool needs_quotes(std::string_view cell) {
  return cell.find_first_of(",\"\r\n") != std::string_view::npos;
}

void write_csv_cell(std::string_view cell, std::ostream& out) {
  if (!needs_quotes(cell)) {
    out << cell;
    return;
  }
  out << '"';
  for (char c : cell) {
    if (c == '"')
      out << '"';
    out << c;
  }
  out << '"';
}

google::protobuf::util::JsonPrintOptions json_options() {
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.always_print_primitive_fields = true;
  options.preserve_proto_field_names = false;
  return options;
}

google::protobuf::Value to_value(const google::protobuf::Message& message) {
  std::string json;
  google::protobuf::Value value;
  google::protobuf::util::JsonPrintOptions options = json_options();
  options.add_whitespace = false;
  (void)google::protobuf::util::MessageToJsonString(message, &json, options);
  (void)google::protobuf::util::JsonStringToMessage(json, &value);
  return value;
}


}  // namespace

namespace detail {

std::string integer(std::int64_t value) {
  return std::to_string(value);
}

void write_key_values(const std::vector<std::pair<std::string, std::string>>& lines,
                      std::ostream& out) {
  std::size_t width = 0;
  for (const auto& [key, value] : lines)
    width = std::max(width, key.size());
  for (const auto& [key, value] : lines)
    out << key << std::string(width - key.size() + 2, ' ') << value << '\n';
}

}  // namespace detail

using detail::integer;
using detail::write_key_values;

std::optional<OutputFormat> parse_output_format(std::string_view name) {
  if (name == "table")
    return OutputFormat::kTable;
  if (name == "csv")
    return OutputFormat::kCsv;
  if (name == "json")
    return OutputFormat::kJson;
  return std::nullopt;
}

std::string format_number(double value, bool csv_precise) {
  char buffer[64];
  const auto result = csv_precise ? std::to_chars(buffer, buffer + sizeof buffer, value)
                                  : std::to_chars(buffer, buffer + sizeof buffer, value,
                                                  std::chars_format::general, 6);
  return std::string(buffer, result.ptr);
}

namespace {

// A fraction in [0, 1] as a percentage with one decimal, as a person reads a progress bar:
// "86.4%", and "100%" only when it is done.
std::string percent(double fraction) {
  if (fraction >= 1.0)
    return "100%";
  char buffer[16];
  std::snprintf(buffer, sizeof buffer, "%.1f%%", std::min(100.0 * std::max(fraction, 0.0), 99.9));
  return buffer;
}

}  // namespace

std::string format_unix_ms(std::int64_t unix_ms) {
  if (unix_ms == 0)
    return "-";
  const std::time_t seconds = static_cast<std::time_t>(unix_ms / 1000);
  std::tm utc{};
  gmtime_r(&seconds, &utc);
  char buffer[32];
  const std::size_t length = std::strftime(buffer, sizeof buffer, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return std::string(buffer, length);
}

const char* job_state_name(v1::JobState state) {
  switch (state) {
    case v1::QUEUED:
      return "QUEUED";
    case v1::RUNNING:
      return "RUNNING";
    case v1::SUCCEEDED:
      return "SUCCEEDED";
    case v1::FAILED:
      return "FAILED";
    case v1::CANCELLING:
      return "CANCELLING";
    case v1::CANCELLED:
      return "CANCELLED";
    default:
      return "UNSPECIFIED";
  }
}

void write_csv(const Table& table, std::ostream& out) {
  for (std::size_t c = 0; c < table.columns.size(); ++c) {
    if (c > 0)
      out << ',';
    write_csv_cell(table.columns[c].csv_header, out);
  }
  out << '\n';
  for (const auto& row : table.rows) {
    for (std::size_t c = 0; c < row.size(); ++c) {
      if (c > 0)
        out << ',';
      write_csv_cell(row[c], out);
    }
    out << '\n';
  }
}

void write_aligned(const Table& table, std::ostream& out) {
  std::vector<std::size_t> widths(table.columns.size());
  for (std::size_t c = 0; c < table.columns.size(); ++c)
    widths[c] = table.columns[c].table_header.size();
  for (const auto& row : table.rows) {
    for (std::size_t c = 0; c < row.size() && c < widths.size(); ++c)
      widths[c] = std::max(widths[c], row[c].size());
  }
  const auto write_row = [&](const auto& cell_of) {
    std::string line;
    for (std::size_t c = 0; c < table.columns.size(); ++c) {
      const std::string& cell = cell_of(c);
      const std::string padding(widths[c] - std::min(widths[c], cell.size()), ' ');
      if (c > 0)
        line += "  ";
      line += table.columns[c].numeric ? padding + cell : cell + padding;
    }
    line.erase(line.find_last_not_of(' ') + 1);
    out << line << '\n';
  };
  write_row([&](std::size_t c) -> const std::string& { return table.columns[c].table_header; });
  static const std::string kEmpty;
  for (const auto& row : table.rows)
    write_row(
        [&](std::size_t c) -> const std::string& { return c < row.size() ? row[c] : kEmpty; });
}

void write_json(const google::protobuf::Message& message, std::ostream& out) {
  std::string json;
  (void)google::protobuf::util::MessageToJsonString(message, &json, json_options());
  out << json;
  if (json.empty() || json.back() != '\n')
    out << '\n';
}

std::vector<std::string> split_csv_line(std::string_view line) {
  std::vector<std::string> cells(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cells.back() += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cells.back() += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      cells.emplace_back();
    } else {
      cells.back() += c;
    }
  }
  return cells;
}

namespace {

const char* phase_name(v1::Phase phase) {
  switch (phase) {
    case v1::PREPARATION:
      return "preparation";
    case v1::LOADING:
      return "loading";
    case v1::DONE:
      return "done";
    default:
      return "";
  }
}

}  // namespace

Table series_table(const v1::GetSeriesResponse& series, bool csv_precise) {
  Table table;
  table.columns = {{"step", "step"},
                   {"phase", "phase", false},
                   {"progress", "progress"},
                   {"time_s", "t [s]"},
                   {"u_z_m", "u_z [m]"},
                   {"h_m", "h [m]"},
                   {"force_N", "F [N]"},
                   {"force_peak_N", "F peak [N]"},
                   {"fracture_area_m2", "A [m^2]"},
                   {"fragments", "fragments"},
                   {"kinetic_energy_J", "E_kin [J]"},
                   {"sweeps", "sweeps"},
                   {"residual", "residual"},
                   {"steps_per_s", "steps/s"},
                   {"inertial_number", "I"},
                   {"applied_load_N", "F(t) [N]"},
                   {"stop_reason", "stop", false}};
  const auto number = [&](double value) { return format_number(value, csv_precise); };
  // Absent values (the plate before loading, a progress older servers did not record) are
  // empty cells, never 0.
  const auto present = [&](bool has, double value) { return has ? number(value) : std::string(); };
  for (const v1::SeriesSample& s : series.samples()) {
    table.rows.push_back(
        {integer(s.step()), phase_name(s.phase()), present(s.has_progress(), s.progress()),
         number(s.time()), present(s.has_plate_displacement(), s.plate_displacement()),
         present(s.has_plate_height(), s.plate_height()),
         present(s.has_plate_force(), s.plate_force()), number(s.plate_force_peak()),
         number(s.fracture_area()), integer(s.fragments()), number(s.kinetic_energy()),
         integer(s.sweeps()), number(s.residual()), number(s.steps_per_second()),
         present(s.has_inertial_number(), s.inertial_number()),
         present(s.has_applied_load(), s.applied_load()), s.stop_reason()});
  }
  return table;
}

Table fragments_table(const v1::GetFragmentsResponse& fragments, bool csv_precise) {
  Table table;
  table.columns = {{"id", "id"},
                   {"parent", "parent"},
                   {"generation", "gen"},
                   {"birth_step", "birth step"},
                   {"birth_u_z_m", "birth u_z [m]"},
                   {"birth_force_N", "birth F [N]"},
                   {"volume_m3", "V [m^3]"},
                   {"diameter_m", "d [m]"},
                   {"death_step", "death step"},
                   {"death", "death", false}};
  const auto number = [&](double value) { return format_number(value, csv_precise); };
  for (const v1::Fragment& f : fragments.fragments()) {
    table.rows.push_back({unsigned_integer(f.id()), unsigned_integer(f.parent()),
                          integer(f.generation()), integer(f.birth_step()),
                          number(f.birth_plate_displacement()), number(f.birth_plate_load()),
                          number(f.volume()), number(f.diameter()), integer(f.death_step()),
                          f.death()});
  }
  return table;
}

Table distribution_table(const v1::Distribution& d, bool csv_precise) {
  Table table;
  table.columns = {{"quantity", "quantity", false}, {"x", "x"}, {"value", "value"}, {"sd", "sd"}};
  const auto number = [&](double value) { return format_number(value, csv_precise); };
  for (int i = 0; i < d.x_size(); ++i) {
    const std::string value =
        i < d.cumulative_volume_fraction_size() ? number(d.cumulative_volume_fraction(i)) : "";
    const std::string sd = i < d.cumulative_volume_fraction_sd_size()
                               ? number(d.cumulative_volume_fraction_sd(i))
                               : "";
    table.rows.push_back({"cumulative_volume_fraction", number(d.x(i)), value, sd});
  }
  for (int i = 0; i < d.bin_centres_size(); ++i) {
    if (i < d.number_density_size())
      table.rows.push_back(
          {"number_density", number(d.bin_centres(i)), number(d.number_density(i)), ""});
  }
  for (int i = 0; i < d.bin_centres_size(); ++i) {
    if (i < d.volume_density_size())
      table.rows.push_back(
          {"volume_density", number(d.bin_centres(i)), number(d.volume_density(i)), ""});
  }
  table.rows.push_back({"log_normal_mu", "", number(d.log_normal_mu()), ""});
  table.rows.push_back({"log_normal_sigma", "", number(d.log_normal_sigma()), ""});
  table.rows.push_back(
      {"power_law_alpha", "", number(d.power_law_alpha()), number(d.power_law_alpha_error())});
  table.rows.push_back({"log_normal_fragments", "", integer(d.log_normal_fragments()), ""});
  table.rows.push_back({"log_normal_meaningful", "", integer(d.log_normal_meaningful()), ""});
  table.rows.push_back({"power_law_fragments", "", integer(d.power_law_fragments()), ""});
  table.rows.push_back({"power_law_meaningful", "", integer(d.power_law_meaningful()), ""});
  table.rows.push_back({"realizations", "", integer(d.realizations()), ""});
  table.rows.push_back({"fragments", "", integer(d.fragments()), ""});
  if (!d.sweep_field().empty())
    table.rows.push_back({"sweep_value", "", number(d.sweep_value()), ""});
  return table;
}

Table studies_table(const v1::ListStudiesResponse& studies) {
  Table table;
  table.columns = {{"name", "NAME", false},
                   {"state", "STATE", false},
                   {"job_count", "JOBS"},
                   {"jobs_succeeded", "OK"},
                   {"jobs_failed", "FAILED"},
                   {"jobs_cancelled", "CANCELLED"},
                   {"create_time", "CREATED", false},
                   {"update_time", "UPDATED", false},
                   {"scene_name", "SCENE", false}};
  for (const v1::Study& s : studies.studies()) {
    table.rows.push_back({s.name(), job_state_name(s.state()), integer(s.job_count()),
                          integer(s.jobs_succeeded()), integer(s.jobs_failed()),
                          integer(s.jobs_cancelled()), format_unix_ms(s.create_time_unix_ms()),
                          format_unix_ms(s.update_time_unix_ms()), s.scene().name()});
  }
  return table;
}

Table jobs_table(const v1::ListJobsResponse& jobs) {
  Table table;
  table.columns = {{"name", "JOB", false},        {"seed", "SEED"},
                   {"sweep_value", "SWEEP"},      {"state", "STATE", false},
                   {"progress", "PROGRESS"},      {"step", "STEP"},
                   {"sweep_cap_steps", "CAPPED"}, {"updated", "UPDATED", false},
                   {"slurm_job", "SLURM", false}, {"detail", "DETAIL", false}};
  for (const v1::Job& j : jobs.jobs()) {
    const std::string detail = j.state() == v1::FAILED ? j.error() : j.stop_reason();
    table.rows.push_back({j.name(), unsigned_integer(j.seed()),
                          format_number(j.sweep_value(), false), job_state_name(j.state()),
                          percent(j.progress()), integer(j.step()),
                          integer(j.sweep_cap_steps()), format_unix_ms(j.update_time_unix_ms()),
                          j.slurm_job(), detail});
  }
  return table;
}

void write_series(const v1::GetSeriesResponse& series, OutputFormat format, std::ostream& out) {
  switch (format) {
    case OutputFormat::kJson:
      return write_json(series, out);
    case OutputFormat::kCsv:
      return write_csv(series_table(series, true), out);
    case OutputFormat::kTable:
      return write_aligned(series_table(series, false), out);
  }
}

void write_fragments(const v1::GetFragmentsResponse& fragments, OutputFormat format,
                     std::ostream& out) {
  switch (format) {
    case OutputFormat::kJson:
      return write_json(fragments, out);
    case OutputFormat::kCsv:
      return write_csv(fragments_table(fragments, true), out);
    case OutputFormat::kTable:
      return write_aligned(fragments_table(fragments, false), out);
  }
}

void write_studies(const v1::ListStudiesResponse& studies, OutputFormat format, std::ostream& out) {
  switch (format) {
    case OutputFormat::kJson:
      return write_json(studies, out);
    case OutputFormat::kCsv:
      return write_csv(studies_table(studies), out);
    case OutputFormat::kTable:
      return write_aligned(studies_table(studies), out);
  }
}

void write_study(const v1::Study& study, const v1::ListJobsResponse& jobs, OutputFormat format,
                 std::ostream& out) {
  if (format == OutputFormat::kJson) {
    google::protobuf::Struct combined;
    (*combined.mutable_fields())["study"] = to_value(study);
    google::protobuf::ListValue* list = (*combined.mutable_fields())["jobs"].mutable_list_value();
    for (const v1::Job& job : jobs.jobs())
      *list->add_values() = to_value(job);
    return write_json(combined, out);
  }
  if (format == OutputFormat::kCsv)
    return write_csv(jobs_table(jobs), out);
  std::string seeds;
  for (std::uint64_t seed : study.seeds()) {
    if (!seeds.empty())
      seeds += ' ';
    seeds += std::to_string(seed);
  }
  std::vector<std::pair<std::string, std::string>> lines = {
      {"name", study.name()},
      {"scene", study.scene().name()},
      {"state", job_state_name(study.state())},
      {"jobs", integer(study.job_count()) + " (" + integer(study.jobs_succeeded()) +
                   " succeeded, " + integer(study.jobs_failed()) + " failed, " +
                   integer(study.jobs_cancelled()) + " cancelled)"},
      {"seeds", seeds},
      {"created", format_unix_ms(study.create_time_unix_ms())},
      {"updated", format_unix_ms(study.update_time_unix_ms())}};
  if (!study.sweep().field().empty()) {
    std::string values;
    for (double value : study.sweep().values()) {
      if (!values.empty())
        values += ' ';
      values += format_number(value, false);
    }
    lines.push_back({"sweep", study.sweep().field() + " = " + values});
  }
  std::string stages;
  for (const std::string& entry : study.stages())
    stages += (stages.empty() ? "" : ", ") + entry;
  lines.push_back({"stages", stages});
  for (const std::string& entry : study.stages_by_sweep())
    lines.push_back({"stages at", entry});
  write_key_values(lines, out);
  out << '\n';
  write_aligned(jobs_table(jobs), out);
  for (const v1::Job& job : jobs.jobs()) {
    for (const std::string& warning : job.warnings())
      out << "warning: " << job.name() << ": " << warning << '\n';
  }
}

void write_job(const v1::Job& job, OutputFormat format, std::ostream& out) {
  if (format == OutputFormat::kJson)
    return write_json(job, out);
  v1::ListJobsResponse one;
  *one.add_jobs() = job;
  if (format == OutputFormat::kCsv)
    return write_csv(jobs_table(one), out);
  write_key_values({{"name", job.name()},
                    {"state", job_state_name(job.state())},
                    {"seed", unsigned_integer(job.seed())},
                    {"sweep value", format_number(job.sweep_value(), false)},
                    {"progress", percent(job.progress())},
                    {"step", integer(job.step())},
                    {"steps at the sweep cap", integer(job.sweep_cap_steps())},
                    {"stop reason", job.stop_reason()},
                    {"slurm job", job.slurm_job()},
                    {"error", job.error()},
                    {"created", format_unix_ms(job.create_time_unix_ms())},
                    {"updated", format_unix_ms(job.update_time_unix_ms())}},
                   out);
  for (const std::string& warning : job.warnings())
    out << "warning: " << warning << '\n';
}

}  // namespace crush::client
