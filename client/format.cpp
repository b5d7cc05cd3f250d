#include "client/format.h"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <ctime>
#include <ostream>

#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>

namespace crush::client {
namespace {

namespace v1 = crush::v1;

std::string integer(std::int64_t value) {
  return std::to_string(value);
}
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

void write_key_values(const std::vector<std::pair<std::string, std::string>>& lines,
                      std::ostream& out) {
  std::size_t width = 0;
  for (const auto& [key, value] : lines)
    width = std::max(width, key.size());
  for (const auto& [key, value] : lines)
    out << key << std::string(width - key.size() + 2, ' ') << value << '\n';
}

}  // namespace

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
         present(s.has_inertial_number(), s.inertial_number()), s.stop_reason()});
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

namespace {

// "h 0.025 m" / "F 20000 N" of a snapshot's trigger.
std::string target_text(const std::string& trigger, double value) {
  return trigger == "height" ? "h " + format_number(value, false) + " m"
                             : "F " + format_number(value, false) + " N";
}

// The indices [first, last) of the grid worth printing: from the last point before the CVF
// leaves 0 to the first point where it reaches 1 (the rest repeats 0 or 1).
std::pair<int, int> informative_range(const v1::Distribution& d) {
  const int n = std::min(d.x_size(), d.cumulative_volume_fraction_size());
  int first = 0;
  while (first + 1 < n && d.cumulative_volume_fraction(first + 1) == 0.0)
    ++first;
  int last = n;
  while (last - 1 > first && d.cumulative_volume_fraction(last - 2) >= 1.0)
    --last;
  return {first, last};
}

std::string fit_note(int fragments, bool meaningful, const char* range) {
  return "  (" + integer(fragments) + " fragments with " + range + ")" +
         (meaningful ? "" : "  NOT MEANINGFUL: too few fragments");
}

}  // namespace

void write_distribution(const v1::Distribution& d, OutputFormat format, std::ostream& out) {
  if (format == OutputFormat::kJson)
    return write_json(d, out);
  if (format == OutputFormat::kCsv)
    return write_csv(distribution_table(d, true), out);
  const auto number = [](double value) { return format_number(value, false); };
  std::vector<std::pair<std::string, std::string>> lines = {{"name", d.name()}};
  if (!d.sweep_field().empty())
    lines.push_back({"sweep value", d.sweep_field() + " = " + number(d.sweep_value())});
  lines.push_back({"realizations", integer(d.realizations())});
  lines.push_back({"fragments", integer(d.fragments())});
  if (d.snapshots_size() > 0) {
    const v1::SnapshotUsed& first = d.snapshots(0);
    lines.push_back({"snapshot", "the one for " + target_text(first.trigger(), first.target()) +
                                     " of each realization (below)"});
  }
  lines.push_back(
      {"log-normal fit",
       "mu " + number(d.log_normal_mu()) + "  sigma " + number(d.log_normal_sigma()) +
           "  (of ln(d/d_max), volume CDF)" +
           fit_note(d.log_normal_fragments(), d.log_normal_meaningful(), "d/d_max >= 0.001")});
  lines.push_back(
      {"power-law tail",
       "alpha " + number(d.power_law_alpha()) + " +- " + number(d.power_law_alpha_error()) +
           "  (density above 0.2 d_max)" +
           fit_note(d.power_law_fragments(), d.power_law_meaningful(), "d/d_max >= 0.2")});
  write_key_values(lines, out);
  if (d.snapshots_size() > 0) {
    Table snapshots;
    snapshots.columns = {{"job", "job", false},      {"h_m", "h [m]"},
                         {"force_N", "F [N]"},       {"step", "step"},
                         {"fragments", "fragments"}, {"same_step", "same step as", false}};
    for (const v1::SnapshotUsed& s : d.snapshots()) {
      std::string same;
      for (double target : s.same_step_targets())
        same += (same.empty() ? "" : ", ") + target_text(s.trigger(), target);
      snapshots.rows.push_back({s.job(), number(s.plate_height()), number(s.plate_force()),
                                s.step() < 0 ? "?" : integer(s.step()), integer(s.fragments()),
                                same});
    }
    out << '\n';
    write_aligned(snapshots, out);
  }
  if (d.warnings_size() > 0) {
    out << '\n';
    for (const std::string& warning : d.warnings())
      out << "warning: " << warning << '\n';
  }
  Table cumulative;
  cumulative.columns = {{"x", "d/d_max"}, {"cvf", "CVF"}, {"cvf_sd", "CVF sd"}};
  const auto [first, last] = informative_range(d);
  for (int i = first; i < last; ++i) {
    cumulative.rows.push_back({number(d.x(i)), number(d.cumulative_volume_fraction(i)),
                               i < d.cumulative_volume_fraction_sd_size()
                                   ? number(d.cumulative_volume_fraction_sd(i))
                                   : ""});
  }
  out << "\ncumulative volume fraction, where it changes (" << last - first << " of " << d.x_size()
      << " grid points; the rest are 0 below and 1 above):\n";
  write_aligned(cumulative, out);
  Table densities;
  densities.columns = {{"bin_centre", "bin centre"},
                       {"fragments", "number density"},
                       {"volume_density", "volume density"}};
  int empty_bins = 0;
  for (int i = 0; i < d.bin_centres_size(); ++i) {
    const double number_density = i < d.number_density_size() ? d.number_density(i) : 0.0;
    const double volume_density = i < d.volume_density_size() ? d.volume_density(i) : 0.0;
    if (number_density == 0.0 && volume_density == 0.0) {
      ++empty_bins;
      continue;
    }
    densities.rows.push_back(
        {number(d.bin_centres(i)), number(number_density), number(volume_density)});
  }
  out << "\ndensities on log bins of d/d_max (" << densities.rows.size() << " non-empty bins; "
      << empty_bins << " empty bins not shown):\n";
  write_aligned(densities, out);
}

namespace {

// The head of a network answer: what it pooled and which snapshot each realization gave.
template <typename Message>
void write_network_head(const Message& m, std::vector<std::pair<std::string, std::string>> lines,
                        std::ostream& out) {
  const auto number = [](double value) { return format_number(value, false); };
  lines.insert(lines.begin(), {"name", m.name()});
  if (!m.sweep_field().empty())
    lines.insert(lines.begin() + 1,
                 {"sweep value", m.sweep_field() + " = " + number(m.sweep_value())});
  lines.insert(lines.begin() + (m.sweep_field().empty() ? 1 : 2),
               {"realizations", integer(m.realizations())});
  if (m.snapshots_size() > 0) {
    lines.push_back({"snapshot", "the one for F " + number(m.snapshots(0).target()) +
                                     " N of each realization (below)"});
  }
  write_key_values(lines, out);
  Table snapshots;
  snapshots.columns = {{"job", "job", false},
                       {"h_m", "h [m]"},
                       {"force_N", "F [N]"},
                       {"step", "step"},
                       {"contacts", "contacts"},
                       {"grains", "grains"},
                       {"same_step", "same step as", false}};
  for (const v1::NetworkSnapshotUsed& s : m.snapshots()) {
    std::string same;
    for (double target : s.same_step_targets())
      same += (same.empty() ? "F " : ", F ") + number(target) + " N";
    snapshots.rows.push_back({s.job(), number(s.plate_height()), number(s.plate_force()),
                              integer(s.step()), integer(s.contacts()), integer(s.grains()), same});
  }
  out << '\n';
  write_aligned(snapshots, out);
  if (m.warnings_size() > 0) {
    out << '\n';
    for (const std::string& warning : m.warnings())
      out << "warning: " << warning << '\n';
  }
  out << '\n';
}

Table anisotropy_table(const v1::Anisotropy& a, bool csv_precise) {
  const auto number = [&](double value) { return format_number(value, csv_precise); };
  Table table;
  table.columns = {{"phi_deg", "phi [deg]"},
                   {"fn_star_all", "<f_n>* all"},
                   {"fn_star_all_sd", "sd"},
                   {"fn_star_young", "<f_n>* gen < 4"},
                   {"fn_star_young_sd", "sd"}};
  for (int b = 0; b < a.phi_centre_size(); ++b) {
    table.rows.push_back({number(a.phi_centre(b)), number(a.fn_star_all(b)),
                          number(a.fn_star_all_sd(b)), number(a.fn_star_young(b)),
                          number(a.fn_star_young_sd(b))});
  }
  return table;
}

Table coordination_table(const v1::Coordination& c, bool csv_precise) {
  const auto number = [&](double value) { return format_number(value, csv_precise); };
  Table table;
  table.columns = {{"x_centre", "d/d_max"},
                   {"grains", "grains"},
                   {"mean_coordination", "<z>"},
                   {"mean_coordination_sd", "sd"}};
  for (int b = 0; b < c.x_centre_size(); ++b) {
    table.rows.push_back({number(c.x_centre(b)), integer(c.grains(b)),
                          number(c.mean_coordination(b)), number(c.mean_coordination_sd(b))});
  }
  return table;
}

}  // namespace

void write_anisotropy(const v1::Anisotropy& a, OutputFormat format, std::ostream& out) {
  if (format == OutputFormat::kJson)
    return write_json(a, out);
  if (format == OutputFormat::kCsv)
    return write_csv(anisotropy_table(a, true), out);
  write_network_head(
      a,
      {{"contacts", integer(a.contacts()) + " grain pairs (" + integer(a.young_contacts()) +
                        " between grains of generation < 4)"}},
      out);
  write_aligned(anisotropy_table(a, false), out);
}

void write_coordination(const v1::Coordination& c, OutputFormat format, std::ostream& out) {
  if (format == OutputFormat::kJson)
    return write_json(c, out);
  if (format == OutputFormat::kCsv)
    return write_csv(coordination_table(c, true), out);
  const auto number = [](double value) { return format_number(value, false); };
  const std::string fit =
      c.fit_bins() == 0 ? std::string("none")
                        : "<z> = " + number(c.fit_amplitude()) + " exp(" + number(c.fit_rate()) +
                              " x), c +- " + number(c.fit_rate_error()) + " (" +
                              integer(c.fit_bins()) + " bins with d/d_max in [0.3, 1])";
  write_network_head(c, {{"exponential fit", fit}}, out);
  write_aligned(coordination_table(c, false), out);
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
