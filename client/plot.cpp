#include "client/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "client/format.h"

namespace crush::client {
namespace {

// A gnuplot single-quoted string: '' stands for one quote.
std::string gnuplot_quoted(const std::string& text) {
  std::string quoted = "'";
  for (char c : text) {
    quoted += c;
    if (c == '\'')
      quoted += '\'';
  }
  return quoted + "'";
}

// A POSIX shell single-quoted word.
std::string shell_quoted(const std::string& text) {
  std::string quoted = "'";
  for (char c : text)
    quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

grpc::Status write_file(const std::string& path, const std::string& text) {
  std::ofstream file(path, std::ios::binary);
  file << text;
  file.close();
  if (!file)
    return {grpc::StatusCode::INVALID_ARGUMENT, "cannot write " + path};
  return grpc::Status::OK;
}

grpc::Status run_gnuplot(const PlotFiles& files) {
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0) {
    return {grpc::StatusCode::FAILED_PRECONDITION,
            "gnuplot not found (install gnuplot-nox); the data is in " + files.data};
  }
  const std::string command = "gnuplot " + shell_quoted(files.script) + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr)
    return {grpc::StatusCode::FAILED_PRECONDITION, "cannot run gnuplot"};
  std::string output;
  char buffer[512];
  while (std::fgets(buffer, sizeof buffer, pipe) != nullptr)
    output += buffer;
  if (pclose(pipe) != 0) {
    std::string first_line = output.substr(0, output.find('\n'));
    return {grpc::StatusCode::FAILED_PRECONDITION,
            "gnuplot failed on " + files.script + (first_line.empty() ? "" : ": " + first_line)};
  }
  return grpc::Status::OK;
}

grpc::Status write_and_plot(const PlotFiles& files, const std::string& data,
                            const std::string& script) {
  if (grpc::Status status = write_file(files.data, data); !status.ok())
    return status;
  if (grpc::Status status = write_file(files.script, script); !status.ok())
    return status;
  return run_gnuplot(files);
}

std::string preamble(const PlotFiles& files, const std::string& title) {
  return "set terminal pngcairo size 900,600 noenhanced\n"
         "set output " +
         gnuplot_quoted(files.png) +
         "\n"
         "set datafile separator ','\n"
         "set title " +
         gnuplot_quoted(title) + "\nset grid\n";
}

}  // namespace

PlotFiles PlotFiles::for_png(const std::string& png) {
  std::filesystem::path base(png);
  PlotFiles files;
  files.png = png;
  if (base.extension() == ".png") {
    files.data = std::filesystem::path(base).replace_extension(".csv").string();
    files.script = std::filesystem::path(base).replace_extension(".gp").string();
  } else {
    files.data = png + ".csv";
    files.script = png + ".gp";
  }
  return files;
}

std::string series_plot_script(const PlotFiles& files, const std::string& title,
                               const std::vector<std::string>& columns, ForceCurve force) {
  // gnuplot's 1-based column of a CSV header (every one asked for is in series_table).
  const auto column = [&](const std::string& header) {
    const auto at = std::find(columns.begin(), columns.end(), header);
    return std::to_string(at - columns.begin() + 1);
  };
  const bool applied = force == ForceCurve::kAppliedLoad;
  const std::string u_z = "($" + column("u_z_m") + "*100)";
  return preamble(files, title) +
         "set key top left\n"
         "set xlabel 'plate displacement u_z [cm]'\n"
         "set ylabel 'top plate force F [kN]'\n"
         "set y2label 'fracture area A [cm^2]'\n"
         "set ytics nomirror\nset y2tics\n"
         "plot " +
         gnuplot_quoted(files.data) + " skip 1 using " + u_z + ":($" +
         column(applied ? "applied_load_N" : "force_peak_N") + "/1000) with lines title " +
         (applied ? "'applied load F(t)'" : "'F (peak contact force per sample)'") +
         ", '' skip 1 using " + u_z + ":($" + column("fracture_area_m2") +
         "*1e4) axes x1y2 with lines title 'A'\n";
}

// Columns: 1 d/d_max, 2 CVF, 3 its standard deviation over realizations; the log-normal fit
// dashed over them.
std::string distribution_plot_script(const PlotFiles& files, const std::string& title,
                                     const crush::v1::Distribution& distribution, double x_low) {
  std::string fit;
  if (distribution.log_normal_sigma() > 0.0) {
    fit = ", 0.5 * erfc(-(log(x) - (" + format_number(distribution.log_normal_mu(), true) +
          ")) / (" + format_number(distribution.log_normal_sigma(), true) +
          " * sqrt(2))) with lines dt 2 lw 2 title " +
          gnuplot_quoted(distribution.log_normal_meaningful()
                             ? "log-normal fit"
                             : "log-normal fit (not meaningful: too few fragments)");
  }
  // x over the data, on a log axis only where it spans more than a decade.
  const bool log_x = x_low < 0.1;
  return preamble(files, title) + "set key top left\n" + (log_x ? "set logscale x\n" : "") +
         "set xrange [" + format_number(log_x ? x_low / 1.5 : std::max(0.0, x_low - 0.02), true) +
         ":" + (log_x ? "1.2" : "1.01") +
         "]\n"
         "set xlabel 'd / d_max'\n"
         "set ylabel 'cumulative volume fraction'\n"
         "set yrange [0:1.05]\n"
         "plot " +
         gnuplot_quoted(files.data) +
         " skip 1 using 1:($2-$3):($2+$3) with filledcurves fs transparent solid 0.25 "
         "title 'mean +- sd over realizations', '' skip 1 using 1:2 with lines lw 2 title "
         "'mean'" +
         fit + "\n";
}

double power_law_amplitude(const crush::v1::Distribution& distribution) {
  const double alpha = distribution.power_law_alpha();
  const double x_min = distribution.power_law_x_min();
  if (!(alpha > 0.0) || !(x_min > 0.0))
    return 0.0;
  double sum = 0.0;
  int bins = 0;
  const int n = std::min(distribution.bin_centres_size(), distribution.number_density_size());
  for (int i = 0; i < n; ++i) {
    const double x = distribution.bin_centres(i), density = distribution.number_density(i);
    if (x >= x_min && density > 0.0) {
      sum += std::log(density) + alpha * std::log(x);
      ++bins;
    }
  }
  return bins > 0 ? std::exp(sum / bins) : 0.0;
}

// Columns: 1 d/d_max, 2 number density (bins with a positive density only: log axes); the
// fitted power law dashed over [x_min, 1], x_min dotted.
std::string density_plot_script(const PlotFiles& files, const std::string& title,
                                const crush::v1::Distribution& distribution) {
  std::string fit, tail_start;
  if (const double amplitude = power_law_amplitude(distribution); amplitude > 0.0) {
    const std::string x_min = format_number(distribution.power_law_x_min(), true);
    tail_start = "set arrow from " + x_min + ", graph 0 to " + x_min + ", graph 1 nohead dt 3\n";
    fit = ", [" + x_min + ":1] " + format_number(amplitude, true) + " * x**(-" +
          format_number(distribution.power_law_alpha(), true) +
          ") with lines dt 2 lw 2 title " +
          gnuplot_quoted("power law above " +
                         format_number(distribution.power_law_x_min(), false) +
                         " d_max, alpha " + format_number(distribution.power_law_alpha(), false) +
                         " +- " + format_number(distribution.power_law_alpha_error(), false) +
                         (distribution.power_law_meaningful()
                              ? ""
                              : " (not meaningful: too few fragments)"));
  }
  return preamble(files, title) +
         "set key bottom left\n"
         "set logscale xy\n"
         "set xlabel 'd / d_max'\n"
         "set ylabel 'number density of d / d_max'\n" +
         tail_start + "plot " + gnuplot_quoted(files.data) +
         " skip 1 using 1:2 with points pt 7 title " +
         gnuplot_quoted(std::to_string(distribution.fragments()) + " fragments") + fit + "\n";
}

grpc::Status plot_series(const crush::v1::GetSeriesResponse& series, const std::string& title,
                         const PlotFiles& files) {
  if (series.samples().empty())
    return {grpc::StatusCode::FAILED_PRECONDITION, "no series samples to plot yet"};
  const Table table = series_table(series, true);
  std::vector<std::string> columns;
  for (const Table::Column& c : table.columns)
    columns.push_back(c.csv_header);
  const bool applied = std::any_of(series.samples().begin(), series.samples().end(),
                                   [](const auto& s) { return s.has_applied_load(); });
  std::ostringstream data;
  write_csv(table, data);
  return write_and_plot(
      files, data.str(),
      series_plot_script(files, title, columns,
                         applied ? ForceCurve::kAppliedLoad : ForceCurve::kPeakContactForce));
}

namespace {

grpc::Status plot_density(const crush::v1::Distribution& distribution, const std::string& title,
                          const PlotFiles& files) {
  Table table;
  table.columns = {{"d_over_dmax", ""}, {"number_density", ""}};
  const int n = std::min(distribution.bin_centres_size(), distribution.number_density_size());
  for (int i = 0; i < n; ++i) {
    if (distribution.number_density(i) > 0.0)
      table.rows.push_back({format_number(distribution.bin_centres(i), true),
                            format_number(distribution.number_density(i), true)});
  }
  if (table.rows.empty())
    return {grpc::StatusCode::FAILED_PRECONDITION, "the distribution has no density to plot"};
  std::ostringstream data;
  write_csv(table, data);
  return write_and_plot(files, data.str(), density_plot_script(files, title, distribution));
}

}  // namespace

grpc::Status plot_distribution(const crush::v1::Distribution& distribution,
                               const std::string& title, const PlotFiles& files,
                               PsdPicture picture) {
  if (picture == PsdPicture::kNumberDensity)
    return plot_density(distribution, title, files);
  if (distribution.x().empty())
    return {grpc::StatusCode::FAILED_PRECONDITION, "the distribution has no points to plot"};
  Table table;
  table.columns = {{"d_over_dmax", ""},
                   {"cumulative_volume_fraction", ""},
                   {"cumulative_volume_fraction_sd", ""}};
  // x limited to the data: from the last grid point where the CVF is 0 to the first where it
  // is 1.
  const int n = std::min(distribution.x_size(), distribution.cumulative_volume_fraction_size());
  int first = 0, last = n;
  while (first + 1 < n && distribution.cumulative_volume_fraction(first + 1) == 0.0)
    ++first;
  while (last - 1 > first && distribution.cumulative_volume_fraction(last - 2) >= 1.0)
    --last;
  for (int i = first; i < last; ++i) {
    const auto at = [&](const google::protobuf::RepeatedField<double>& values) {
      return format_number(i < values.size() ? values.Get(i) : 0.0, true);
    };
    table.rows.push_back({format_number(distribution.x(i), true),
                          at(distribution.cumulative_volume_fraction()),
                          at(distribution.cumulative_volume_fraction_sd())});
  }
  std::ostringstream data;
  write_csv(table, data);
  return write_and_plot(
      files, data.str(),
      distribution_plot_script(files, title, distribution, distribution.x(first)));
}

}  // namespace crush::client
