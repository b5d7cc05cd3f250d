// The CLI's views of distributions and contact networks: write_distribution,
// write_anisotropy and write_coordination (format.h).
#include <algorithm>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "client/format.h"
#include "client/format_internal.h"

namespace crush::client {

namespace v1 = crush::v1;
using detail::integer;
using detail::write_key_values;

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

// The first row is the pooled collapse under the name asked for, then one per realization.
Table realizations_table(const v1::Collapse& c, bool csv_precise) {
  Table table;
  table.columns = {{"name", "name", false}, {"heights", "heights"}, {"gamma", "gamma"}};
  table.rows.push_back(
      {c.name() + " (pooled)", integer(c.targets_size()), format_number(c.gamma(), csv_precise)});
  for (const v1::RealizationCollapse& r : c.per_realization()) {
    table.rows.push_back({r.job(), integer(r.heights()),
                          r.has_gamma() ? format_number(r.gamma(), csv_precise) : ""});
  }
  return table;
}

}  // namespace

void write_collapse(const v1::Collapse& c, OutputFormat format, std::ostream& out) {
  if (format == OutputFormat::kJson)
    return write_json(c, out);
  if (format == OutputFormat::kCsv)
    return write_csv(realizations_table(c, true), out);
  const auto number = [](double value) { return format_number(value, false); };
  std::vector<std::pair<std::string, std::string>> lines = {{"name", c.name()}};
  if (!c.sweep_field().empty())
    lines.push_back({"sweep value", c.sweep_field() + " = " + number(c.sweep_value())});
  lines.push_back({"realizations", integer(c.realizations())});
  lines.push_back({"gamma", number(c.gamma()) + "  (of the mean CVFs; spread " +
                                number(c.spread()) + "; the paper: about 0.7)"});
  lines.push_back({"per realization", number(c.gamma_mean()) + " +- " + number(c.gamma_sd()) +
                                          "  (mean and sd of " + integer(c.realizations_fitted()) +
                                          " realizations' own gammas)"});
  write_key_values(lines, out);
  Table targets;
  targets.columns = {{"target", "target h [m]"}, {"mean_h", "mean h [m]"}};
  for (int t = 0; t < c.targets_size(); ++t) {
    targets.rows.push_back({number(c.targets(t)), t < c.mean_plate_heights_size()
                                                      ? number(c.mean_plate_heights(t))
                                                      : ""});
  }
  out << '\n';
  write_aligned(targets, out);
  out << '\n';
  write_aligned(realizations_table(c, false), out);
  if (c.warnings_size() > 0) {
    out << '\n';
    for (const std::string& warning : c.warnings())
      out << "warning: " << warning << '\n';
  }
}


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

}  // namespace crush::client
